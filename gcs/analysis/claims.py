"""The paper's claims of Sections 4.1 and 4.2, as orderings a campaign can test.

Each claim says that one controller has the smallest value of a metric among some controllers
(Tables 3-5 for the error indices, the energies of eq. (71) in the text), with the paper's values.
A campaign of the experiment a claim belongs to tests it seed by seed (gcs.stats: paired
Wilcoxon signed-rank tests, Holm-corrected): holds, reversed or not significant.
"""
from __future__ import annotations

from gcs.config.paper import PAPER, PAPER_ENERGY

INDEX = ("IAE", "ISE", "ITAE", "ITSE")


def _table(exp, table, best, text):
    t = PAPER[table]
    return [{"experiment": exp, "id": f"{table}-{k}", "metric": f"{t['group']}_{k}", "best": best,
             "among": list(t["rows"]), "source": f"{t['title']}, {k}", "text": text,
             "paper": {c: v[i] for c, v in t["rows"].items()}} for i, k in enumerate(INDEX)]


CLAIMS = (
    # Section 4.1, the circle: PD, DSMC, ISMC
    _table("paper_circle", "table3", "ISMC", "the ISMC has the least attitude error")
    + _table("paper_circle", "table4", "DSMC", "the DSMC has the least altitude error")
    + [{"experiment": "paper_circle", "id": "energy-4.1", "metric": "energy", "best": "DSMC",
        "among": ["PD", "DSMC", "ISMC"], "source": "Section 4.1 text (eq. 71)",
        "text": "the DSMC uses the least energy", "paper": dict(PAPER_ENERGY["circle"])},
       {"experiment": "paper_circle", "id": "energy-4.1-PD-ISMC", "metric": "energy", "best": "PD",
        "among": ["PD", "ISMC"], "source": "Section 4.1 text: PD 15.8 % less than ISMC",
        "text": "the PD uses less energy than the ISMC",
        "paper": {c: PAPER_ENERGY["circle"][c] for c in ("PD", "ISMC")}}]
    # Section 4.2, the rose: ISMC, ASMC, H-infinity
    + _table("paper_rose", "table5", "ISMC", "the ISMC has the least translation error")
    + [{"experiment": "paper_rose", "id": f"attitude-4.2-{k}", "metric": f"attitude_{k}", "best": "ASMC",
        "among": ["ISMC", "ASMC", "HINF"], "source": f"Section 4.2 text and Fig. 8 (no table), {k}",
        "text": "the ASMC has the best attitude behaviour", "paper": {}} for k in INDEX]
    + [{"experiment": "paper_rose", "id": "energy-4.2", "metric": "energy", "best": "HINF",
        "among": ["ISMC", "ASMC", "HINF"], "source": "Section 4.2 text (eq. 71)",
        "text": "the H-infinity law uses the least energy (0.074 % below the ASMC)",
        "paper": dict(PAPER_ENERGY["rose"])},
       {"experiment": "paper_rose", "id": "energy-4.2-ASMC-ISMC", "metric": "energy", "best": "ASMC",
        "among": ["ASMC", "ISMC"], "source": "Section 4.2 text: ASMC 16.79 % less than ISMC",
        "text": "the ASMC uses less energy than the ISMC",
        "paper": {c: PAPER_ENERGY["rose"][c] for c in ("ASMC", "ISMC")}}]
)


def for_experiment(name: str, controllers) -> list:
    """The claims of experiment `name` whose controllers were all flown."""
    have = set(controllers)
    return [c for c in CLAIMS if c["experiment"] == name and set(c["among"]) <= have]
