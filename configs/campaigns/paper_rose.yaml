# Section 4.2 over many gust realisations: ISMC, ASMC and H-infinity on the four-leaf rose, 32
# seeds, 500 s each. `gcs campaign configs/campaigns/paper_rose.yaml --out results/campaign_rose`.
experiment: ../experiments/paper_rose.yaml
seeds: 1-32
controllers: [ISMC, ASMC, HINF]
duration: 500
