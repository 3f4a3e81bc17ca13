#include "shelfbot/src/drivers/ur_rtde/bridge.h"

#include <ur_rtde/dashboard_client.h>
#include <ur_rtde/rtde_control_interface.h>
#include <ur_rtde/rtde_io_interface.h>
#include <ur_rtde/rtde_receive_interface.h>

#include <vector>

namespace shelfbot {

static rust::Vec<double> to_rust(const std::vector<double> &v) {
  rust::Vec<double> out;
  for (double x : v) out.push_back(x);
  return out;
}

static std::vector<double> to_std(rust::Slice<const double> s) { return std::vector<double>(s.begin(), s.end()); }

UrRtde::UrRtde(const std::string &host) : host_(host) {
  control_ = std::make_unique<ur_rtde::RTDEControlInterface>(host_);
  receive_ = std::make_unique<ur_rtde::RTDEReceiveInterface>(host_);
  io_ = std::make_unique<ur_rtde::RTDEIOInterface>(host_);
  dashboard_ = std::make_unique<ur_rtde::DashboardClient>(host_);
  dashboard_->connect();
}

UrRtde::~UrRtde() {
  if (control_) control_->disconnect();
  if (receive_) receive_->disconnect();
  if (io_) io_->disconnect();
  if (dashboard_) dashboard_->disconnect();
}

rust::Vec<double> UrRtde::actual_q() const { return to_rust(receive_->getActualQ()); }
rust::Vec<double> UrRtde::actual_qd() const { return to_rust(receive_->getActualQd()); }
rust::Vec<double> UrRtde::actual_tcp_pose() const { return to_rust(receive_->getActualTCPPose()); }
double UrRtde::timestamp() const { return receive_->getTimestamp(); }
int32_t UrRtde::robot_mode() const { return receive_->getRobotMode(); }
int32_t UrRtde::safety_mode() const { return receive_->getSafetyMode(); }
bool UrRtde::async_running() const { return control_->getAsyncOperationProgressEx().isAsyncOperationRunning(); }
bool UrRtde::program_running() const { return control_->isProgramRunning(); }
bool UrRtde::move_j(rust::Slice<const double> q, double speed, double accel) const {
  return control_->moveJ(to_std(q), speed, accel, true);
}
bool UrRtde::move_l(rust::Slice<const double> pose, double speed, double accel) const {
  return control_->moveL(to_std(pose), speed, accel, true);
}
void UrRtde::stop_j(double decel) const { control_->stopJ(decel, false); }
bool UrRtde::reupload_script() const { return control_->reuploadScript(); }
void UrRtde::unlock_protective_stop() const { dashboard_->unlockProtectiveStop(); }
bool UrRtde::set_tool_digital_out(int32_t pin, bool high) const { return io_->setToolDigitalOut(pin, high); }
bool UrRtde::tool_digital_out(int32_t pin) const { return receive_->getDigitalOutState(16 + pin); }

std::unique_ptr<UrRtde> ur_rtde_connect(rust::Str host) { return std::make_unique<UrRtde>(std::string(host)); }

}  // namespace shelfbot
