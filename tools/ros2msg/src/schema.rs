//! `.msg` texts and `ros2msg` schemas (the MCAP `ros2msg` schema encoding:
//! the type's text, then each type it uses, after a line of 80 `=` and a
//! line `MSG: pkg/Type`).

/// One ROS 2 message type as a recording names and describes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schema {
    /// The type's name, `pkg/msg/Type` (MCAP schema name, rosbag2 type).
    pub name: &'static str,
    /// The type's own `.msg` text.
    pub msg: &'static str,
    /// The full `ros2msg` schema: [`Schema::msg`] then its dependencies.
    pub schema: &'static str,
}

/// The line separating a schema's sections (80 `=`), without its line end.
pub const SEPARATOR: &str =
    "================================================================================";

/// One dependency section: a newline-ended separator, `MSG: $name`, the text.
macro_rules! dep {
    ($name:literal, $file:literal) => {
        concat!(
            "================================================================================\n",
            "MSG: ",
            $name,
            "\n",
            include_str!(concat!("../msg/std/", $file))
        )
    };
}

/// A type of package `fnnpid_msgs`, `msg/$type.msg`: it uses no other
/// type, so its schema is its text.
macro_rules! fnnpid_msg {
    ($type:literal) => {
        Schema {
            name: concat!("fnnpid_msgs/msg/", $type),
            msg: include_str!(concat!("../msg/", $type, ".msg")),
            schema: include_str!(concat!("../msg/", $type, ".msg")),
        }
    };
}

/// `fnnpid_msgs/msg/PlantState`.
pub const PLANT_STATE: Schema = fnnpid_msg!("PlantState");

/// `fnnpid_msgs/msg/JointCommand`.
pub const JOINT_COMMAND: Schema = fnnpid_msg!("JointCommand");

/// `fnnpid_msgs/msg/Telemetry`.
pub const TELEMETRY: Schema = fnnpid_msg!("Telemetry");

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: Schema = Schema {
    name: "sensor_msgs/msg/JointState",
    msg: include_str!("../msg/std/sensor_msgs.JointState.msg"),
    schema: concat!(
        include_str!("../msg/std/sensor_msgs.JointState.msg"),
        dep!("std_msgs/Header", "std_msgs.Header.msg"),
        dep!("builtin_interfaces/Time", "builtin_interfaces.Time.msg"),
    ),
};

/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: Schema = Schema {
    name: "geometry_msgs/msg/WrenchStamped",
    msg: include_str!("../msg/std/geometry_msgs.WrenchStamped.msg"),
    schema: concat!(
        include_str!("../msg/std/geometry_msgs.WrenchStamped.msg"),
        dep!("std_msgs/Header", "std_msgs.Header.msg"),
        dep!("builtin_interfaces/Time", "builtin_interfaces.Time.msg"),
        dep!("geometry_msgs/Wrench", "geometry_msgs.Wrench.msg"),
        dep!("geometry_msgs/Vector3", "geometry_msgs.Vector3.msg"),
    ),
};

/// The three types of package `fnnpid_msgs`, as `(file name, text)`: what a
/// ROS 2 package `fnnpid_msgs` holds in its `msg/` folder.
pub const FNNPID_MSGS: [(&str, &str); 3] = [
    ("PlantState.msg", PLANT_STATE.msg),
    ("JointCommand.msg", JOINT_COMMAND.msg),
    ("Telemetry.msg", TELEMETRY.msg),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schema_is_its_text_then_each_dependency_after_a_separator() {
        let sections: Vec<&str> = WRENCH_STAMPED.schema.split(SEPARATOR).collect();
        assert_eq!(sections.len(), 5);
        assert_eq!(sections[0], WRENCH_STAMPED.msg);
        assert!(sections[1].starts_with("\nMSG: std_msgs/Header\n"));
        assert!(sections[4].starts_with("\nMSG: geometry_msgs/Vector3\n"));
        assert_eq!(JOINT_STATE.schema.matches(SEPARATOR).count(), 2);
        assert!(!PLANT_STATE.schema.contains(SEPARATOR));
        for s in [
            PLANT_STATE,
            JOINT_COMMAND,
            TELEMETRY,
            JOINT_STATE,
            WRENCH_STAMPED,
        ] {
            assert!(s.msg.ends_with('\n'), "{}", s.name);
        }
    }
}
