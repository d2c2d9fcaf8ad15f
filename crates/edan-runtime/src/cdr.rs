//! Self-describing recording of the loop's payloads: each message type lists its fields
//! once ([`Fields::visit`]), and that one list gives the ROS 2 `.msg` schema text, the CDR
//! encoding (little-endian XCDR1, what Foxglove and `mcap_ros2` decode) and the decoding
//! replay uses. Field names are flat (`arm_q`, `encoders_counts`).

use crate::messages::*;
use edan_hw::{CommandFrame, InputFrame, SensorFrame, Stamp};

/// A visitor over a message's fields, in wire order.
pub trait Visitor {
    /// A `uint8`.
    fn u8(&mut self, name: &str, x: &mut u8);
    /// A `uint32`.
    fn u32(&mut self, name: &str, x: &mut u32);
    /// A `uint64`.
    fn u64(&mut self, name: &str, x: &mut u64);
    /// A `float64`.
    fn f64(&mut self, name: &str, x: &mut f64);
    /// A fixed array of `float64` (by default: its elements in order, which is also their
    /// CDR layout).
    fn f64s(&mut self, name: &str, x: &mut [f64]) {
        for v in x {
            self.f64(name, v)
        }
    }
    /// A fixed array of `uint32`.
    fn u32s(&mut self, name: &str, x: &mut [u32]) {
        for v in x {
            self.u32(name, v)
        }
    }
    /// A fixed array of `uint8`.
    fn u8s(&mut self, name: &str, x: &mut [u8]) {
        for v in x {
            self.u8(name, v)
        }
    }
}

/// A recordable message.
pub trait Fields: Copy + Default {
    /// ROS-style type name (`edan_msgs/msg/SensorFrame`).
    const TYPE: &'static str;
    /// Visit every field in order.
    fn visit(&mut self, v: &mut dyn Visitor);
    /// The first field of each group appended to this message after recordings of it were
    /// made, oldest first: a buffer that ends exactly where one of them would start is an
    /// older version of the message, and decodes with the fields from that group on set by
    /// [`Fields::mark_missing`].
    const APPENDED: &'static [&'static str] = &[];
    /// Mark the fields from appended group `from` on as not recorded (NaN for measurements).
    fn mark_missing(&mut self, _from: usize) {}
}

/// The `.msg` text of `T`.
pub fn schema<T: Fields>() -> String {
    struct S(String);
    impl S {
        fn line(&mut self, t: &str, name: &str) {
            self.0.push_str(&format!("{t} {name}\n"));
        }
    }
    impl Visitor for S {
        fn u8(&mut self, n: &str, _: &mut u8) {
            self.line("uint8", n)
        }
        fn u32(&mut self, n: &str, _: &mut u32) {
            self.line("uint32", n)
        }
        fn u64(&mut self, n: &str, _: &mut u64) {
            self.line("uint64", n)
        }
        fn f64(&mut self, n: &str, _: &mut f64) {
            self.line("float64", n)
        }
        fn f64s(&mut self, n: &str, x: &mut [f64]) {
            self.line(&format!("float64[{}]", x.len()), n)
        }
        fn u32s(&mut self, n: &str, x: &mut [u32]) {
            self.line(&format!("uint32[{}]", x.len()), n)
        }
        fn u8s(&mut self, n: &str, x: &mut [u8]) {
            self.line(&format!("uint8[{}]", x.len()), n)
        }
    }
    let mut s = S(String::new());
    T::default().visit(&mut s);
    s.0
}

/// The field names, their element counts and whether they are `float64`, in order (for
/// readers that build columns).
pub fn columns<T: Fields>() -> Vec<(String, usize, bool)> {
    struct C(Vec<(String, usize, bool)>);
    impl Visitor for C {
        fn u8(&mut self, n: &str, _: &mut u8) {
            self.0.push((n.into(), 1, false))
        }
        fn u32(&mut self, n: &str, _: &mut u32) {
            self.0.push((n.into(), 1, false))
        }
        fn u64(&mut self, n: &str, _: &mut u64) {
            self.0.push((n.into(), 1, false))
        }
        fn f64(&mut self, n: &str, _: &mut f64) {
            self.0.push((n.into(), 1, true))
        }
        fn f64s(&mut self, n: &str, x: &mut [f64]) {
            self.0.push((n.into(), x.len(), true))
        }
        fn u32s(&mut self, n: &str, x: &mut [u32]) {
            self.0.push((n.into(), x.len(), false))
        }
        fn u8s(&mut self, n: &str, x: &mut [u8]) {
            self.0.push((n.into(), x.len(), false))
        }
    }
    let mut c = C(Vec::new());
    T::default().visit(&mut c);
    c.0
}

/// CDR writer (little endian, alignment relative to the end of the 4-byte header).
struct Writer<'a>(&'a mut Vec<u8>);
impl Writer<'_> {
    fn align(&mut self, n: usize) {
        while (self.0.len() - 4) % n != 0 {
            self.0.push(0);
        }
    }
}
impl Visitor for Writer<'_> {
    fn u8(&mut self, _: &str, x: &mut u8) {
        self.0.push(*x)
    }
    fn u32(&mut self, _: &str, x: &mut u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes())
    }
    fn u64(&mut self, _: &str, x: &mut u64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes())
    }
    fn f64(&mut self, _: &str, x: &mut f64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes())
    }
    fn u8s(&mut self, _: &str, x: &mut [u8]) {
        self.0.extend_from_slice(x)
    }
}

/// Encode `m` as CDR into `out` (cleared first).
pub fn encode<T: Fields>(m: &T, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]); // CDR_LE
    let mut copy = *m;
    copy.visit(&mut Writer(out));
}

/// Why a CDR buffer did not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Not little-endian plain CDR.
    #[error("unsupported CDR encapsulation {0:?}")]
    Header([u8; 2]),
    /// The buffer ended inside the named field.
    #[error("message ends inside field `{0}`")]
    Short(String),
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    err: Option<DecodeError>,
    /// The buffer ended exactly before this field (no partial field).
    clean_end: bool,
}
impl Reader<'_> {
    fn take(&mut self, name: &str, n: usize, align: usize) -> Option<&[u8]> {
        if self.err.is_some() {
            return None;
        }
        if self.pos == self.buf.len() {
            self.clean_end = true;
        }
        while (self.pos - 4) % align != 0 {
            self.pos += 1;
        }
        if self.pos + n > self.buf.len() {
            self.err = Some(DecodeError::Short(name.into()));
            return None;
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Some(s)
    }
}
impl Visitor for Reader<'_> {
    fn u8(&mut self, n: &str, x: &mut u8) {
        if let Some(b) = self.take(n, 1, 1) {
            *x = b[0]
        }
    }
    fn u32(&mut self, n: &str, x: &mut u32) {
        if let Some(b) = self.take(n, 4, 4) {
            *x = u32::from_le_bytes(b.try_into().unwrap())
        }
    }
    fn u64(&mut self, n: &str, x: &mut u64) {
        if let Some(b) = self.take(n, 8, 8) {
            *x = u64::from_le_bytes(b.try_into().unwrap())
        }
    }
    fn f64(&mut self, n: &str, x: &mut f64) {
        if let Some(b) = self.take(n, 8, 8) {
            *x = f64::from_le_bytes(b.try_into().unwrap())
        }
    }
    fn u8s(&mut self, n: &str, x: &mut [u8]) {
        if let Some(b) = self.take(n, x.len(), 1) {
            x.copy_from_slice(b)
        }
    }
}

/// Decode a CDR buffer.
pub fn decode<T: Fields>(buf: &[u8]) -> Result<T, DecodeError> {
    if buf.len() < 4 || buf[0] != 0 || buf[1] != 1 {
        return Err(DecodeError::Header([buf.first().copied().unwrap_or(0), buf.get(1).copied().unwrap_or(0)]));
    }
    let mut m = T::default();
    let mut r = Reader { buf, pos: 4, err: None, clean_end: false };
    m.visit(&mut r);
    match r.err {
        // An older version of the message, recorded before fields were appended.
        Some(DecodeError::Short(f)) if r.clean_end && T::APPENDED.contains(&f.as_str()) => {
            m.mark_missing(T::APPENDED.iter().position(|a| *a == f).unwrap_or(0));
            Ok(m)
        }
        Some(e) => Err(e),
        None => Ok(m),
    }
}

/// A stamp's two fields, named `<prefix>tick` and `<prefix>time_ns` (names are static:
/// decoding a long log visits millions of messages).
macro_rules! stamp {
    ($v:expr, $prefix:literal, $s:expr) => {{
        let s: &mut Stamp = $s;
        $v.u64(concat!($prefix, "tick"), &mut s.tick);
        $v.u64(concat!($prefix, "time_ns"), &mut s.time_ns);
    }};
}

impl Fields for SensorFrame {
    const TYPE: &'static str = "edan_msgs/msg/SensorFrame";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        stamp!(v, "encoders_", &mut self.encoders.stamp);
        v.u32s("encoders_counts", &mut self.encoders.counts);
        stamp!(v, "arm_", &mut self.arm.stamp);
        v.f64s("arm_q", &mut self.arm.q);
        v.f64s("arm_dq", &mut self.arm.dq);
        v.f64s("arm_tau_sensed", &mut self.arm.tau_sensed);
        v.u32("arm_status", &mut self.arm.status);
        v.u32("arm_reserved", &mut self.arm.reserved);
        stamp!(v, "hand_", &mut self.hand.stamp);
        v.u8("hand_state", &mut self.hand.state);
        stamp!(v, "head_switch_", &mut self.head_switch.stamp);
        v.u8("head_switch_level", &mut self.head_switch.level);
    }
}

impl Fields for CommandFrame {
    const TYPE: &'static str = "edan_msgs/msg/CommandFrame";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        stamp!(v, "arm_", &mut self.arm.stamp);
        v.f64s("arm_tau", &mut self.arm.tau);
        v.u8("arm_brake", &mut self.arm.brake);
        v.u8s("arm_cmd_reserved", &mut self.arm.reserved);
        stamp!(v, "analog_", &mut self.analog.stamp);
        v.f64s("analog_volts", &mut self.analog.volts);
        v.u8("analog_inhibit", &mut self.analog.inhibit);
        v.u8s("analog_reserved", &mut self.analog.reserved);
        stamp!(v, "hand_", &mut self.hand.stamp);
        v.u8("hand_grasp", &mut self.hand.grasp);
    }
}

impl Fields for InputFrame {
    const TYPE: &'static str = "edan_msgs/msg/InputFrame";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.f64s("axes", &mut self.axes);
        v.u8("source", &mut self.source);
        v.u8("valid", &mut self.valid);
    }
}

impl Fields for EventFrame {
    const TYPE: &'static str = "edan_msgs/msg/EventFrame";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.u32("count", &mut self.count);
        let mut kinds = [0u8; MAX_EVENTS];
        let mut args = [0u8; MAX_EVENTS];
        for k in 0..MAX_EVENTS {
            kinds[k] = self.events[k].kind;
            args[k] = self.events[k].arg;
        }
        v.u8s("kinds", &mut kinds);
        v.u8s("args", &mut args);
        for k in 0..MAX_EVENTS {
            self.events[k] = Event { kind: kinds[k], arg: args[k], reserved: [0; 6] };
        }
    }
}

impl Fields for RobotState {
    const TYPE: &'static str = "edan_msgs/msg/RobotState";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.f64s("chair_pose", &mut self.chair_pose);
        v.f64s("eta", &mut self.eta);
        v.f64s("eta_ref", &mut self.eta_ref);
        v.f64s("eta_cmd", &mut self.eta_cmd);
        v.f64s("tau_b", &mut self.tau_b);
        v.f64s("analog_u", &mut self.analog_u);
        v.f64s("ee_pose", &mut self.ee_pose);
        v.f64s("ee_target", &mut self.ee_target);
        v.f64s("tau_cmd", &mut self.tau_cmd);
        v.f64s("tau_ext", &mut self.tau_ext);
        v.f64s("h", &mut self.h);
        v.f64("user_distance", &mut self.user_distance);
        v.u64("fault_tick", &mut self.fault_tick);
        v.u32("head_switch_presses", &mut self.head_switch_presses);
        v.u8("mode", &mut self.mode);
        v.u8("manual_target", &mut self.manual_target);
        v.u8("fault", &mut self.fault);
        v.u8("fault_source", &mut self.fault_source);
        v.u8("estop", &mut self.estop);
        v.u8("safety", &mut self.safety);
        v.u8("grasp", &mut self.grasp);
        v.u8("task", &mut self.task);
        v.u8("task_state", &mut self.task_state);
        v.u8("task_outcome", &mut self.task_outcome);
        v.f64("task_progress", &mut self.task_progress);
        v.f64s("door", &mut self.door);
        v.u8("contact_stop", &mut self.contact_stop);
    }
    // Recordings before the unexpected-contact stop end after `door`.
    const APPENDED: &'static [&'static str] = &["contact_stop"];
}

impl Fields for DoorMsg {
    const TYPE: &'static str = "edan_msgs/msg/DoorDetection";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.f64s("normal", &mut self.normal);
        v.f64s("plane_point", &mut self.plane_point);
        v.f64s("handle_centroid", &mut self.handle_centroid);
        v.f64s("handle_ends", &mut self.handle_ends);
        v.f64("plane_rms", &mut self.plane_rms);
        v.f64("normal_sigma", &mut self.normal_sigma);
        v.f64("handle_sigma", &mut self.handle_sigma);
        v.u32("plane_inliers", &mut self.plane_inliers);
        v.u32("handle_pixels", &mut self.handle_pixels);
    }
}

impl Fields for LoopStats {
    const TYPE: &'static str = "edan_msgs/msg/LoopStats";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.u64("ticks", &mut self.ticks);
        v.u64("last_ns", &mut self.last_ns);
        v.u64("max_ns", &mut self.max_ns);
        v.u64("deadline_misses", &mut self.deadline_misses);
        v.u64("record_drops", &mut self.record_drops);
        v.u64("wake_late_ns", &mut self.wake_late_ns);
        v.u64("refused", &mut self.refused);
        v.u8("realtime", &mut self.realtime);
        v.u8("fifo", &mut self.fifo);
        v.u8("locked", &mut self.locked);
    }
}

impl Fields for edan_hw::GroundTruth {
    const TYPE: &'static str = "edan_msgs/msg/GroundTruth";
    fn visit(&mut self, v: &mut dyn Visitor) {
        stamp!(v, "", &mut self.stamp);
        v.f64s("chair", &mut self.chair);
        v.f64s("chair_eta", &mut self.chair_eta);
        v.f64s("beta", &mut self.beta);
        v.f64s("ee", &mut self.ee);
        v.f64("door_angle", &mut self.door_angle);
        v.f64("handle_angle", &mut self.handle_angle);
        v.f64("contact_force", &mut self.contact_force);
        v.f64("door_contact_force", &mut self.door_contact_force);
        v.f64("hand_door_contact_force", &mut self.hand_door_contact_force);
        v.f64("hand_force", &mut self.hand_force);
        v.f64("chair_past_door", &mut self.chair_past_door);
        v.u8("latched", &mut self.latched);
        v.f64("user_distance", &mut self.user_distance);
        v.f64("user_contact_force", &mut self.user_contact_force);
        v.f64("chair_contact_force", &mut self.chair_contact_force);
        v.f64("hand_torque", &mut self.hand_torque);
    }
    // Recordings before the seated user's body end after `latched`; those before the
    // torque-carrying grasp, after `chair_contact_force`.
    const APPENDED: &'static [&'static str] = &["user_distance", "hand_torque"];
    fn mark_missing(&mut self, from: usize) {
        if from == 0 {
            self.user_distance = f64::NAN;
            self.user_contact_force = f64::NAN;
            self.chair_contact_force = f64::NAN;
        }
        self.hand_torque = f64::NAN;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_round_trips_and_its_schema_lists_every_field() {
        let mut s = SensorFrame::default();
        s.stamp.tick = 7;
        s.arm.q[3] = -1.25;
        s.encoders.counts = [u32::MAX, 3];
        s.hand.state = 1;
        s.head_switch.level = 1;
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        assert_eq!(decode::<SensorFrame>(&buf).unwrap(), s);
        let mut e = EventFrame::default();
        e.push(Event::new(EventKind::SetMode, 3));
        encode(&e, &mut buf);
        assert_eq!(decode::<EventFrame>(&buf).unwrap(), e);
        let sch = schema::<SensorFrame>();
        assert!(sch.contains("float64[8] arm_q\n") && sch.contains("uint32[2] encoders_counts\n"), "{sch}");
        // A truncated buffer names the field it ends in.
        let err = decode::<SensorFrame>(&buf[..buf.len().min(40)]).unwrap_err();
        assert!(matches!(err, DecodeError::Short(_)), "{err}");
        assert!(decode::<SensorFrame>(&[1, 0, 0, 0]).is_err(), "big-endian header refused");
    }

    #[test]
    fn older_ground_truth_decodes_with_the_fields_it_lacks_marked_missing() {
        let g = edan_hw::GroundTruth {
            door_angle: 0.3,
            latched: 1,
            user_distance: 0.2,
            user_contact_force: 1.5,
            chair_contact_force: 2.5,
            hand_torque: 3.1,
            ..Default::default()
        };
        let mut buf = Vec::new();
        encode(&g, &mut buf);
        assert_eq!(decode::<edan_hw::GroundTruth>(&buf).unwrap(), g);
        // Before the torque-carrying grasp: the buffer ends after `chair_contact_force`
        // (8 bytes, 8-aligned); only `hand_torque` is missing.
        let before_torque = decode::<edan_hw::GroundTruth>(&buf[..buf.len() - 8]).unwrap();
        assert!(before_torque.hand_torque.is_nan());
        assert_eq!((before_torque.user_distance, before_torque.chair_contact_force), (0.2, 2.5));
        // Before the seated user: it ends after `latched`; all four are missing.
        let before_user = decode::<edan_hw::GroundTruth>(&buf[..buf.len() - 32 - 7]).unwrap();
        assert!(before_user.user_distance.is_nan() && before_user.chair_contact_force.is_nan() && before_user.hand_torque.is_nan());
        assert_eq!((before_user.door_angle, before_user.latched), (0.3, 1));
        // A buffer cut anywhere else is an error.
        assert!(decode::<edan_hw::GroundTruth>(&buf[..buf.len() - 12]).is_err());
    }
}
