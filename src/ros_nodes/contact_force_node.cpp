// contact_force_node: the finger-cable contact force (DESIGN §6) from the F/T sensor, one
// message per wrench sample, for rqt_plot and monitoring.
//
// Subscribes  /ft_sensor/wrench        geometry_msgs/WrenchStamped  sensor frame [N, N·m]
// Publishes   /contact_force           std_msgs/Float64             module |F^C| [N]
//             /contact_force/vector    geometry_msgs/Vector3Stamped F^C [N], the wrench's header
// Parameters  ~d_sc [m] > 0: sensor origin to the contact along sensor z; when unset,
//             ~tool/d_sc (config/robot.yaml loaded into the node's namespace by the launch file).
#include <geometry_msgs/Vector3Stamped.h>
#include <geometry_msgs/WrenchStamped.h>
#include <ros/ros.h>
#include <std_msgs/Float64.h>

#include <stdexcept>
#include <string>

#include "harness_learning/force.hpp"

namespace {

class ContactForceNode {
 public:
  explicit ContactForceNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : d_sc_(readDsc(pnh)) {
    // Validate once at start-up so a bad parameter fails here, not on the first sample.
    harness_learning::contactForce(harness_learning::Wrench::Zero(), d_sc_);
    module_pub_ = nh.advertise<std_msgs::Float64>("contact_force", 100);
    vector_pub_ = nh.advertise<geometry_msgs::Vector3Stamped>("contact_force/vector", 100);
    wrench_sub_ = nh.subscribe("ft_sensor/wrench", 100, &ContactForceNode::onWrench, this,
                               ros::TransportHints().tcpNoDelay());
    ROS_INFO("contact_force_node: d_sc = %.4f m", d_sc_);
  }

 private:
  static double readDsc(const ros::NodeHandle& pnh) {
    double d_sc = 0.0;
    if (pnh.getParam("d_sc", d_sc) || pnh.getParam("tool/d_sc", d_sc)) return d_sc;
    throw std::invalid_argument("parameter " + pnh.resolveName("d_sc") + " (or " +
                                pnh.resolveName("tool/d_sc") + ") is not set");
  }

  void onWrench(const geometry_msgs::WrenchStamped& msg) {
    const auto& f = msg.wrench.force;
    const auto& t = msg.wrench.torque;
    harness_learning::Wrench w;
    w << f.x, f.y, f.z, t.x, t.y, t.z;
    const Eigen::Vector3d fc = harness_learning::contactForceVector(w, d_sc_);
    geometry_msgs::Vector3Stamped vec;
    vec.header = msg.header;
    vec.vector.x = fc.x();
    vec.vector.y = fc.y();
    vec.vector.z = fc.z();
    std_msgs::Float64 module;
    module.data = fc.norm();
    vector_pub_.publish(vec);
    module_pub_.publish(module);
  }

  double d_sc_;
  ros::Publisher module_pub_;
  ros::Publisher vector_pub_;
  ros::Subscriber wrench_sub_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "contact_force_node");
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~");
  try {
    ContactForceNode node(nh, pnh);
    ros::spin();
  } catch (const std::invalid_argument& e) {
    ROS_FATAL("contact_force_node: %s", e.what());
    return 1;
  }
  return 0;
}
