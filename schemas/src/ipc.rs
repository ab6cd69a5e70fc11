//! Messages of the planner service (filled in with the server).
