//! `metadata.yaml`: the rosbag2 metadata writer, `runfolder`'s (one writer:
//! `fnnpid run` and `fnnpid recover` write it too for a recording the logger
//! did not finish, [`runfolder::recording::salvage`]).

pub use runfolder::recording::rosbag::*;
