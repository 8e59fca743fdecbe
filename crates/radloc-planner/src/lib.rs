//! radloc-planner
