"""Ground station: LMI gain synthesis, parameter and mission upload, logging, analysis, reports."""
