"""The paper's numbers that our results stand beside: Tables 3-5 (error indices) and the control
energies of Sections 4.1 and 4.2."""
from __future__ import annotations

PAPER_INDICES = ("IAE", "ISE", "ITAE", "ITSE")     # the order of every row below
PAPER = {
    "table3": {"title": "Table 3, attitude (e_phi, e_theta, e_psi)", "group": "attitude",
               "rows": {"PD": (2.562, 0.079, 526.8, 2.856), "DSMC": (2.533, 0.064, 569.7, 4.842),
                        "ISMC": (1.617, 0.051, 345.6, 0.997)}},
    "table4": {"title": "Table 4, altitude (e_z)", "group": "altitude",
               "rows": {"PD": (10.32, 0.652, 2426, 154.2), "DSMC": (0.8344, 0.0039, 186.4, 0.8275),
                        "ISMC": (10.93, 0.3647, 3463, 110.6)}},
    "table5": {"title": "Table 5, translation (e_x, e_y, e_z), rose", "group": "translation",
               "rows": {"ASMC": (834.5, 3414, 2e5, 8.16e5), "HINF": (817.9, 3407, 1.95e5, 8.12e5),
                        "ISMC": (796.7, 3289, 1.89e5, 7.83e5)}},
}
PAPER_ENERGY = {"circle": {"PD": 1.322e5, "DSMC": 1.253e5, "ISMC": 1.570e5},
                "rose": {"ISMC": 1.614e5, "HINF": 1.342e5, "ASMC": 1.343e5}}


def paper_value(table: str, controller: str, index: str):
    """The paper's value of an index in one of its tables, or None (not given)."""
    row = PAPER.get(table, {}).get("rows", {}).get(controller)
    if row is None or index not in PAPER_INDICES:
        return None
    return row[PAPER_INDICES.index(index)]
