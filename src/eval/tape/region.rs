//! Evaluation over boxes (intervals) and the tape simplified for a box.
