//! radloc-filter
