use super::*;

/// `std_msgs/msg/String`'s hash, in rmw_zenoh's docs/design.md examples.
const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
/// Published hashes of ROS 2 Jazzy (`ros2 topic info -v` of a live
/// `joint_state_broadcaster`; zenoh-pico's and ros-z's generated type
/// tables; rosbags 0.11.9 `Stores.ROS2_JAZZY.hash_rihs01`).
const JOINT_STATE_JAZZY: &str =
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
const WRENCH_STAMPED_JAZZY: &str =
    "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77";

#[test]
fn the_standard_types_hash_as_on_ros2_jazzy() {
    let js = Topic::new("/joint_states", &ros2msg::JOINT_STATE).expect("hash");
    assert_eq!(js.type_hash, JOINT_STATE_JAZZY);
    assert_eq!(js.type_name, "sensor_msgs::msg::dds_::JointState_");
    let w = Topic::new("/contact_wrench", &ros2msg::WRENCH_STAMPED).expect("hash");
    assert_eq!(w.type_hash, WRENCH_STAMPED_JAZZY);
    assert_eq!(w.type_name, "geometry_msgs::msg::dds_::WrenchStamped_");
    assert_eq!(
        js.key(0),
        format!("0/joint_states/sensor_msgs::msg::dds_::JointState_/{JOINT_STATE_JAZZY}")
    );
}

#[test]
fn keys_and_tokens_are_those_of_the_design_document() {
    // design.md: "chatter topic (with ROS_DOMAIN_ID=0 by default)" and with
    // the namespace /robot1.
    assert_eq!(
        topic_key(
            0,
            "/chatter",
            &dds_type_name("std_msgs/msg/String"),
            STRING_HASH
        ),
        format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    assert_eq!(
        topic_key(
            0,
            "/robot1/chatter",
            "std_msgs::msg::dds_::String_",
            STRING_HASH
        ),
        format!("0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    );
    // design.md: the listener node's token, and the talker's publisher.
    let listener = Node {
        domain: 2,
        session_id: "aac3178e146ba6f1fc6e6a4085e77f21".into(),
        node_id: 0,
        enclave: "/".into(),
        namespace: "/".into(),
        name: "listener".into(),
    };
    assert_eq!(
        listener.token(),
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    );
    let talker = Node {
        session_id: "8b20917502ee955ac4476e0266340d5c".into(),
        name: "talker".into(),
        ..listener
    };
    let chatter = Topic {
        fqn: "/chatter",
        ros_type: "std_msgs/msg/String",
        type_name: dds_type_name("std_msgs/msg/String"),
        type_hash: STRING_HASH.into(),
    };
    let depth7 = Qos {
        depth: 7,
        ..Qos::DEFAULT
    };
    assert_eq!(
        talker.publisher_token(10, &chatter, &depth7),
        format!(
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/\
             std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
        )
    );
    assert_eq!(Qos::BRIDGE.to_keyexpr(), "::2,:,:,:,,");
    assert_eq!(Qos::DEFAULT.to_keyexpr(), "::,:,:,:,,");
    assert_eq!(mangle("/fnnpid/state"), "%fnnpid%state");
    assert_eq!(mangle(""), "%");
}

#[test]
fn the_gid_is_the_xxh3_128_of_the_token_and_the_attachment_is_33_bytes() {
    // A live rmw_zenoh_cpp 0.2.13 talker: its /chatter token and the GID in
    // its samples' attachments (xblick's tests/test_ros.py capture).
    let token = format!(
        "@ros2_lv/87/78cf7f7f723020cd89f943acf3eb2710/0/11/MP/%/%/talker/%chatter/\
         std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    );
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
    assert_eq!(hex(&gid(&token)), "31b1bb10e2fda68e3b7018e216540748");
    // Longer than 240 bytes (XXH3's long-input path), against libxxhash 0.8.
    assert_eq!(
        hex(&gid(&"x".repeat(300))),
        "5435c87d60b4d1a57abcd72aea375212"
    );
    // That talker's third sample's attachment, byte for byte.
    let a = attachment(3, 0x18e8_ac39_2df0_a5dc, &gid(&token));
    assert_eq!(
        hex(&a),
        "0300000000000000dca5f02d39ace8181031b1bb10e2fda68e3b7018e216540748"
    );
}
