//! The ROS 2 messages the adapter speaks, as serde structs in the field order and with the types of their `.msg`
//! files (ROS 2 Humble/Jazzy `common_interfaces`), so that CDR, which has no field names, lays them out the way
//! rclcpp and rclpy do. Each type carries its DDS type name (`geometry_msgs::msg::dds_::Twist_`), which DDS matches
//! between a writer and a reader before any sample flows. Round-trip tests against bytes made by Eclipse Cyclone DDS
//! are in `runtime/tests/ros2_cdr.rs`.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A message with its DDS type name.
pub trait RosMsg {
    /// `package::msg::dds_::Name_`, as rmw maps `package/msg/Name`.
    const TYPE_NAME: &'static str;
    /// `package/msg/Name`, as users write it.
    const ROS_NAME: &'static str;
}

macro_rules! ros_msg {
    ($ty:ident, $pkg:literal, $name:literal) => {
        impl RosMsg for $ty {
            const TYPE_NAME: &'static str = concat!($pkg, "::msg::dds_::", $name, "_");
            const ROS_NAME: &'static str = concat!($pkg, "/msg/", $name);
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Point`.
pub type Point = Vector3;

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    /// The `.msg` file's default: the identity rotation.
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: a motion-capture node's pose (vrpn_mocap, mocap4r2, optitrack).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
ros_msg!(PoseStamped, "geometry_msgs", "PoseStamped");

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: vicon_bridge's pose, as the paper's lab published it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
ros_msg!(TransformStamped, "geometry_msgs", "TransformStamped");

/// `geometry_msgs/msg/Twist`: the velocity command ν (linear.x/y/z, angular.z).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}
ros_msg!(Twist, "geometry_msgs", "Twist");

/// `geometry_msgs/msg/TwistStamped`: a measured velocity.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}
ros_msg!(TwistStamped, "geometry_msgs", "TwistStamped");

/// `float64[36]`, a 6×6 covariance: CDR writes a fixed array as its elements, without a length, and serde's
/// own arrays stop at 32.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64 values")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, slot) in c.iter_mut().enumerate() {
                    *slot = a
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`: pose and velocity in one (a vehicle's own odometry, a PX4 bridge).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
ros_msg!(Odometry, "nav_msgs", "Odometry");

/// `std_msgs/msg/Empty`: takeoff and land. IDL has no empty structs, so rosidl gives it one `uint8` member.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Empty {
    pub structure_needs_at_least_one_member: u8,
}
ros_msg!(Empty, "std_msgs", "Empty");

/// The yaw of a pose sample's quaternion and its position, as the diagram's `pose` [x, y, z, ψ].
pub fn pose4(p: &Vector3, q: &Quaternion) -> [f64; 4] {
    [
        p.x,
        p.y,
        p.z,
        ctrlgraph_blocks::quad::velocity::yaw_of_quaternion(q.x, q.y, q.z, q.w),
    ]
}
