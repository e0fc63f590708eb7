use super::*;

#[test]
fn a_wrench_stamped_is_laid_out_as_cdr_says() {
    let mut out = Vec::new();
    let stamp = Time::from_ns(3_000_000_007);
    encode_wrench_stamped(stamp, "world", [1.0, 2.0, 0.0], [0.0; 3], &mut out);
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&3i32.to_le_bytes());
    want.extend_from_slice(&7u32.to_le_bytes());
    want.extend_from_slice(&6u32.to_le_bytes());
    want.extend_from_slice(b"world\0");
    // body offset 18: pad to 24 for the first f64
    want.extend_from_slice(&[0; 6]);
    for x in [1.0f64, 2.0, 0.0, 0.0, 0.0, 0.0] {
        want.extend_from_slice(&x.to_le_bytes());
    }
    assert_eq!(out, want);
}

#[test]
fn a_joint_state_pads_strings_and_sequences() {
    let mut out = Vec::new();
    let js = JointStateRef {
        stamp: Time { sec: 1, nanosec: 2 },
        frame_id: "",
        name: &["joint1", "joint2"],
        position: &[0.5, -0.5],
        velocity: &[1.0, 2.0],
        effort: &[3.0, 4.0],
    };
    encode_joint_state(&js, &mut out);
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&1i32.to_le_bytes());
    want.extend_from_slice(&2u32.to_le_bytes());
    want.extend_from_slice(&1u32.to_le_bytes()); // "" is its NUL
    want.push(0);
    want.extend_from_slice(&[0; 3]); // to 4
    want.extend_from_slice(&2u32.to_le_bytes());
    want.extend_from_slice(&7u32.to_le_bytes());
    want.extend_from_slice(b"joint1\0");
    want.push(0); // to 4
    want.extend_from_slice(&7u32.to_le_bytes());
    want.extend_from_slice(b"joint2\0");
    // body at 39: pad to 40 for the count
    want.push(0);
    for pair in [[0.5f64, -0.5], [1.0, 2.0], [3.0, 4.0]] {
        let body = want.len() - 4;
        want.resize(want.len() + (4 - body % 4) % 4, 0);
        want.extend_from_slice(&2u32.to_le_bytes());
        let body = want.len() - 4;
        want.resize(want.len() + (8 - body % 8) % 8, 0);
        for x in pair {
            want.extend_from_slice(&x.to_le_bytes());
        }
    }
    assert_eq!(out, want);
    let cap = out.capacity();
    encode_joint_state(&js, &mut out);
    assert_eq!(out.capacity(), cap, "a reused buffer does not grow");
}

#[test]
fn time_splits_nanoseconds() {
    assert_eq!(
        Time::from_ns(12_345_678_901),
        Time {
            sec: 12,
            nanosec: 345_678_901
        }
    );
    assert_eq!(Time::from_ns(u64::MAX).sec, i32::MAX);
}
