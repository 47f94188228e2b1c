# Section 4.1 over many gust realisations: PD, DSMC and ISMC on the circle, 32 seeds, 500 s each
# (the gusts act in 160-200 s, inside every run). `gcs campaign configs/campaigns/paper_circle.yaml
# --out results/campaign_circle`; campaign.md gives the paper's claims with their verdicts.
experiment: ../experiments/paper_circle.yaml
seeds: 1-32
controllers: [PD, DSMC, ISMC]
duration: 500
