//! Run metrics and the JSON run report.
