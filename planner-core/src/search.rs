//! Shortest plans on a mapped graph. (To be written.)
