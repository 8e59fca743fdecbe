//! radloc-plot
