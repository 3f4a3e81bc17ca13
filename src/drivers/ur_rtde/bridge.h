// C++ side of the ur_rtde bridge (cargo feature `ur-rtde`): one object owning ur_rtde's
// control, receive and I/O interfaces and a dashboard client. Exceptions become Rust errors
// through cxx's Result.
#pragma once
#include "rust/cxx.h"
#include <memory>
#include <string>

namespace ur_rtde {
class RTDEControlInterface;
class RTDEReceiveInterface;
class RTDEIOInterface;
class DashboardClient;
}  // namespace ur_rtde

namespace shelfbot {

class UrRtde {
 public:
  explicit UrRtde(const std::string &host);
  ~UrRtde();
  rust::Vec<double> actual_q() const;
  rust::Vec<double> actual_qd() const;
  rust::Vec<double> actual_tcp_pose() const;
  double timestamp() const;
  int32_t robot_mode() const;
  int32_t safety_mode() const;
  bool async_running() const;
  bool program_running() const;
  bool move_j(rust::Slice<const double> q, double speed, double accel) const;
  bool move_l(rust::Slice<const double> pose, double speed, double accel) const;
  void stop_j(double decel) const;
  bool reupload_script() const;
  void unlock_protective_stop() const;
  bool set_tool_digital_out(int32_t pin, bool high) const;
  bool tool_digital_out(int32_t pin) const;

 private:
  std::string host_;
  std::unique_ptr<ur_rtde::RTDEControlInterface> control_;
  std::unique_ptr<ur_rtde::RTDEReceiveInterface> receive_;
  std::unique_ptr<ur_rtde::RTDEIOInterface> io_;
  std::unique_ptr<ur_rtde::DashboardClient> dashboard_;
};

std::unique_ptr<UrRtde> ur_rtde_connect(rust::Str host);

}  // namespace shelfbot
