//! The controller's RTDE variable table: every output and input name with its type.
//!
//! After UR's `record_configuration.xml` / RTDE guide (PolyScope 5.11); it holds every
//! variable that ur_rtde 1.6.5's receive, control and I/O interfaces use, the general purpose
//! registers (bit 64-127, int 0-47, double 0-47) and the remaining documented fields.

/// `runtime_state` values (the program state the controller reports).
pub mod runtime {
    /// Stopping.
    pub const STOPPING: u32 = 0;
    /// Stopped.
    pub const STOPPED: u32 = 1;
    /// Playing.
    pub const PLAYING: u32 = 2;
    /// Pausing.
    pub const PAUSING: u32 = 3;
    /// Paused.
    pub const PAUSED: u32 = 4;
    /// Resuming.
    pub const RESUMING: u32 = 5;
}

use super::value::VarType;
use std::collections::HashMap;
use std::sync::OnceLock;

use VarType::*;

const OUTPUTS: &[(&str, VarType)] = &[
    ("timestamp", Double),
    ("target_q", Vector6d),
    ("target_qd", Vector6d),
    ("target_qdd", Vector6d),
    ("target_current", Vector6d),
    ("target_moment", Vector6d),
    ("actual_q", Vector6d),
    ("actual_qd", Vector6d),
    ("actual_qdd", Vector6d),
    ("actual_current", Vector6d),
    ("actual_current_window", Vector6d),
    ("actual_current_as_torque", Vector6d),
    ("actual_moment", Vector6d),
    ("joint_control_output", Vector6d),
    ("actual_TCP_pose", Vector6d),
    ("actual_TCP_speed", Vector6d),
    ("actual_TCP_force", Vector6d),
    ("target_TCP_pose", Vector6d),
    ("target_TCP_speed", Vector6d),
    ("actual_digital_input_bits", U64),
    ("joint_temperatures", Vector6d),
    ("actual_execution_time", Double),
    ("robot_mode", I32),
    ("joint_mode", Vector6Int32),
    ("safety_mode", I32),
    ("safety_status", I32),
    ("actual_tool_accelerometer", Vector3d),
    ("speed_scaling", Double),
    ("target_speed_fraction", Double),
    ("actual_momentum", Double),
    ("actual_main_voltage", Double),
    ("actual_robot_voltage", Double),
    ("actual_robot_current", Double),
    ("actual_joint_voltage", Vector6d),
    ("actual_digital_output_bits", U64),
    ("runtime_state", U32),
    ("elbow_position", Vector3d),
    ("elbow_velocity", Vector3d),
    ("robot_status_bits", U32),
    ("safety_status_bits", U32),
    ("analog_io_types", U32),
    ("standard_analog_input0", Double),
    ("standard_analog_input1", Double),
    ("standard_analog_output0", Double),
    ("standard_analog_output1", Double),
    ("io_current", Double),
    ("euromap67_input_bits", U32),
    ("euromap67_output_bits", U32),
    ("euromap67_24V_voltage", Double),
    ("euromap67_24V_current", Double),
    ("tool_mode", U32),
    ("tool_analog_input_types", U32),
    ("tool_analog_input0", Double),
    ("tool_analog_input1", Double),
    ("tool_output_voltage", I32),
    ("tool_output_current", Double),
    ("tool_temperature", Double),
    ("tcp_force_scalar", Double),
    ("output_bit_registers0_to_31", U32),
    ("output_bit_registers32_to_63", U32),
    ("input_bit_registers0_to_31", U32),
    ("input_bit_registers32_to_63", U32),
    ("tool_output_mode", U8),
    ("tool_digital_output0_mode", U8),
    ("tool_digital_output1_mode", U8),
    ("payload", Double),
    ("payload_cog", Vector3d),
    ("payload_inertia", Vector6d),
    ("script_control_line", U32),
    ("ft_raw_wrench", Vector6d),
    ("joint_position_deviation_ratio", Double),
    ("collision_detection_ratio", Double),
    ("time_scale_source", I32),
];

const INPUTS: &[(&str, VarType)] = &[
    ("speed_slider_mask", U32),
    ("speed_slider_fraction", Double),
    ("standard_digital_output_mask", U8),
    ("standard_digital_output", U8),
    ("configurable_digital_output_mask", U8),
    ("configurable_digital_output", U8),
    ("tool_digital_output_mask", U8),
    ("tool_digital_output", U8),
    ("standard_analog_output_mask", U8),
    ("standard_analog_output_type", U8),
    ("standard_analog_output_0", Double),
    ("standard_analog_output_1", Double),
    ("input_bit_registers0_to_31", U32),
    ("input_bit_registers32_to_63", U32),
    ("external_force_torque", Vector6d),
    ("payload_mass", Double),
    ("payload_cog", Vector3d),
    ("script_control_line", U32),
];

/// A name-to-type table.
#[derive(Debug)]
pub struct VarTable {
    list: Vec<(String, VarType)>,
    index: HashMap<String, usize>,
}

impl VarTable {
    fn build(fixed: &[(&str, VarType)], outputs: bool) -> Self {
        let mut list: Vec<(String, VarType)> =
            fixed.iter().map(|(n, t)| (n.to_string(), *t)).collect();
        for i in 64..128 {
            list.push((format!("input_bit_register_{i}"), Bool));
        }
        for i in 0..48 {
            list.push((format!("input_int_register_{i}"), I32));
        }
        for i in 0..48 {
            list.push((format!("input_double_register_{i}"), Double));
        }
        if outputs {
            for i in 64..128 {
                list.push((format!("output_bit_register_{i}"), Bool));
            }
            for i in 0..48 {
                list.push((format!("output_int_register_{i}"), I32));
            }
            for i in 0..48 {
                list.push((format!("output_double_register_{i}"), Double));
            }
        }
        let index = list
            .iter()
            .enumerate()
            .map(|(i, (n, _))| (n.clone(), i))
            .collect();
        Self { list, index }
    }

    /// The type of a variable.
    pub fn get(&self, name: &str) -> Option<VarType> {
        self.index.get(name).map(|&i| self.list[i].1)
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// All variables in table order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, VarType)> {
        self.list.iter().map(|(n, t)| (n.as_str(), *t))
    }
}

/// Variables a client may subscribe to (setup outputs).
pub fn outputs() -> &'static VarTable {
    static T: OnceLock<VarTable> = OnceLock::new();
    T.get_or_init(|| VarTable::build(OUTPUTS, true))
}

/// Variables a client may write (setup inputs).
pub fn inputs() -> &'static VarTable {
    static T: OnceLock<VarTable> = OnceLock::new();
    T.get_or_init(|| VarTable::build(INPUTS, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ur_rtde_receive_and_control_variables_are_present() {
        // ur_rtde 1.6.5 RTDEReceiveInterface default variables + control interface outputs.
        for n in [
            "timestamp",
            "target_q",
            "target_qd",
            "target_qdd",
            "target_current",
            "target_moment",
            "actual_q",
            "actual_qd",
            "actual_current",
            "joint_control_output",
            "actual_TCP_pose",
            "actual_TCP_speed",
            "actual_TCP_force",
            "target_TCP_pose",
            "target_TCP_speed",
            "actual_digital_input_bits",
            "joint_temperatures",
            "actual_execution_time",
            "robot_mode",
            "joint_mode",
            "safety_mode",
            "actual_tool_accelerometer",
            "speed_scaling",
            "target_speed_fraction",
            "actual_momentum",
            "actual_main_voltage",
            "actual_robot_voltage",
            "actual_robot_current",
            "actual_joint_voltage",
            "actual_digital_output_bits",
            "runtime_state",
            "standard_analog_input0",
            "standard_analog_input1",
            "standard_analog_output0",
            "standard_analog_output1",
            "robot_status_bits",
            "safety_status_bits",
            "ft_raw_wrench",
            "payload",
            "payload_cog",
            "payload_inertia",
            "output_int_register_2",
            "output_int_register_19",
            "output_double_register_12",
            "output_double_register_47",
        ] {
            assert!(outputs().get(n).is_some(), "output {n}");
        }
        for n in [
            "input_int_register_0",
            "input_int_register_23",
            "input_double_register_17",
            "external_force_torque",
            "standard_digital_output_mask",
            "standard_digital_output",
            "tool_digital_output_mask",
            "tool_digital_output",
            "speed_slider_mask",
            "speed_slider_fraction",
            "standard_analog_output_mask",
            "standard_analog_output_type",
            "standard_analog_output_0",
            "standard_analog_output_1",
            "configurable_digital_output_mask",
            "configurable_digital_output",
        ] {
            assert!(inputs().get(n).is_some(), "input {n}");
        }
        assert_eq!(outputs().get("actual_q"), Some(VarType::Vector6d));
        assert_eq!(outputs().get("runtime_state"), Some(VarType::U32));
        assert_eq!(outputs().get("payload_cog"), Some(VarType::Vector3d));
        assert_eq!(inputs().get("actual_q"), None);
        assert!(outputs().len() > 390, "{}", outputs().len());
        assert!(inputs().len() > 170, "{}", inputs().len());
    }
}
