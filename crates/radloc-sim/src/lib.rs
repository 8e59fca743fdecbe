//! radloc-sim
