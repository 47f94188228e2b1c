"""An error index of one's own, written as a user would, outside the source tree: ITTAE, the
integral of t^2 |e| over the mission (late errors weigh still more than in ITAE). Registered by
naming this module in QUAD_INDICES; the scorer, the log analysis, the campaign's metrics and
summary, `gcs analyze` and the report's tables follow the declaration."""
from gcs.analysis.indices import Index

INDICES = (Index("ITTAE", 1, 2, "integral of t^2 |e|", summary=2),)
