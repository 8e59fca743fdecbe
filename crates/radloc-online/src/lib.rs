//! radloc-online
