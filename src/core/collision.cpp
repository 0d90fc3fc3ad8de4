// Arm collision model: see collision.hpp. The chain comes from kdl_parser; capsules from the
// URDF collision shapes; exact segment-box distance by minimising the piecewise-quadratic
// squared distance along the segment; conservative advancement for motions.
// (About 400 lines on purpose: the model, the exact distance and the motion check share the
// capsule data and are read together; kinematics_path.cpp already holds the path code.)
#include "harness_learning/collision.hpp"

#include <urdf/model.h>

#include <algorithm>
#include <cmath>
#include <kdl/chain.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <limits>
#include <map>
#include <stdexcept>

namespace harness_learning {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kSelfJointGap = 4;  // self pairs: capsules at least this many joints apart

Eigen::Isometry3d toEigen(const KDL::Frame& f) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = f.M(r, c);
    t.translation()(r) = f.p(r);
  }
  return t;
}

Eigen::Isometry3d toEigen(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  t.translation() << p.position.x, p.position.y, p.position.z;
  return t;
}

/// Squared distance from p + t d, t in [0, 1], to the box [-h, h] (box frame).
double segmentAabbSquared(const Eigen::Vector3d& p, const Eigen::Vector3d& d,
                          const Eigen::Vector3d& h) {
  double ts[8];
  int n = 0;
  ts[n++] = 0.0;
  ts[n++] = 1.0;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) continue;
    for (const double face : {-h[i], h[i]}) {
      const double t = (face - p[i]) / d[i];
      if (t > 0.0 && t < 1.0) ts[n++] = t;
    }
  }
  for (int i = 1; i < n; ++i) {  // insertion sort of <= 8 values
    for (int k = i; k > 0 && ts[k] < ts[k - 1]; --k) std::swap(ts[k], ts[k - 1]);
  }
  double best = kInf;
  for (int k = 0; k + 1 < n; ++k) {
    const double t0 = ts[k], t1 = ts[k + 1];
    const double tm = 0.5 * (t0 + t1);
    double qa = 0.0, qb = 0.0, qc = 0.0;  // squared distance qa t^2 + qb t + qc on [t0, t1]
    for (int i = 0; i < 3; ++i) {
      const double x = p[i] + tm * d[i];
      double e;
      if (x > h[i]) {
        e = p[i] - h[i];
      } else if (x < -h[i]) {
        e = p[i] + h[i];
      } else {
        continue;
      }
      qa += d[i] * d[i];
      qb += 2.0 * e * d[i];
      qc += e * e;
    }
    double t = qb > 0.0 ? t0 : t1;
    if (qa > 0.0) t = std::clamp(-qb / (2.0 * qa), t0, t1);
    best = std::min(best, (qa * t + qb) * t + qc);
  }
  return std::max(best, 0.0);
}

/// Pose of a URDF joint's origin, its child link frame, relative to the parent link frame.
Eigen::Isometry3d jointOrigin(const urdf::Joint& j) {
  return toEigen(j.parent_to_joint_origin_transform);
}

}  // namespace

double segmentBoxDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Box& box) {
  const Eigen::Isometry3d inv = box.pose.inverse();
  const Eigen::Vector3d p = inv * a;
  return std::sqrt(segmentAabbSquared(p, inv * b - p, box.half_extents));
}

double segmentSegmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                              const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
  // Ericson, Real-Time Collision Detection, 5.1.9.
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double eps = 1e-12;
  double s = 0.0, t = 0.0;
  if (a <= eps && e <= eps) return r.norm();
  if (a <= eps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= eps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > eps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p0 + s * d1) - (q0 + t * d2)).norm();
}

struct ArmCollisionModel::Impl {
  std::vector<std::string> names;
  Eigen::VectorXd lower, upper;
  KDL::Chain chain;
  std::vector<int> joint_index;  // per segment: index in q, -1 for a fixed joint
  std::vector<Box> boxes;
  std::vector<Capsule> capsules;  // in their link frames (API)
  std::vector<int> frame;         // per capsule: chain frame (0 = base, k = after segment k-1)
  std::vector<Eigen::Vector3d> fa, fb;  // per capsule: end points in that chain frame
  struct Pair {
    int capsule;
    int box;    // >= 0: capsule vs box
    int other;  // box < 0: capsule vs capsule
  };
  std::vector<Pair> pairs;
  Eigen::MatrixXd rate;  // (pairs, n): the pair distance changes by <= rate * |dq| [m]

  std::vector<Eigen::Isometry3d> frames(const Eigen::VectorXd& q) const {
    std::vector<Eigen::Isometry3d> f(chain.getNrOfSegments() + 1);
    KDL::Frame acc = KDL::Frame::Identity();
    f[0] = Eigen::Isometry3d::Identity();
    for (unsigned int s = 0; s < chain.getNrOfSegments(); ++s) {
      const int j = joint_index[s];
      acc = acc * chain.getSegment(s).pose(j >= 0 ? q[j] : 0.0);
      f[s + 1] = toEigen(acc);
    }
    return f;
  }

  void checkJoints(const Eigen::VectorXd& q) const {
    if (q.size() != static_cast<Eigen::Index>(names.size())) {
      throw std::invalid_argument("q has " + std::to_string(q.size()) + " values, expected " +
                                  std::to_string(names.size()));
    }
    if (!q.allFinite()) throw std::invalid_argument("q has a non-finite value");
  }

  void distances(const Eigen::VectorXd& q, Eigen::VectorXd& out) const {
    const auto f = frames(q);
    std::vector<Eigen::Vector3d> a(capsules.size()), b(capsules.size());
    for (size_t c = 0; c < capsules.size(); ++c) {
      a[c] = f[frame[c]] * fa[c];
      b[c] = f[frame[c]] * fb[c];
    }
    out.resize(static_cast<Eigen::Index>(pairs.size()));
    for (size_t k = 0; k < pairs.size(); ++k) {
      const Pair& p = pairs[k];
      const double r = capsules[p.capsule].radius;
      double d;
      if (p.box >= 0) {
        d = segmentBoxDistance(a[p.capsule], b[p.capsule], boxes[p.box]) - r;
      } else {
        d = segmentSegmentDistance(a[p.capsule], b[p.capsule], a[p.other], b[p.other]) - r -
            capsules[p.other].radius;
      }
      out[static_cast<Eigen::Index>(k)] = std::max(d, 0.0);
    }
  }
};

ArmCollisionModel::ArmCollisionModel(const std::string& urdf_xml, std::vector<Box> boxes,
                                     const std::string& base_link, const std::string& tip_link,
                                     bool self_collision)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  urdf::Model model;
  if (!model.initString(urdf_xml)) throw std::invalid_argument("urdf_xml does not parse");
  KDL::Tree tree;
  if (!kdl_parser::treeFromUrdfModel(model, tree) || !tree.getChain(base_link, tip_link, m.chain)) {
    throw std::invalid_argument("no KDL chain from '" + base_link + "' to '" + tip_link + "'");
  }
  std::map<std::string, int> frame_of{{base_link, 0}};
  std::vector<int> joints_before{0};  // movable joints up to each frame
  std::vector<double> length{0.0};    // summed joint-origin distances up to each frame [m]
  for (unsigned int s = 0; s < m.chain.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = m.chain.getSegment(s);
    int j = -1;
    if (seg.getJoint().getType() != KDL::Joint::None) {
      const auto uj = model.getJoint(seg.getJoint().getName());
      if (!uj || !uj->limits || uj->type != urdf::Joint::REVOLUTE) {
        throw std::invalid_argument("joint '" + seg.getJoint().getName() +
                                    "' must be revolute with limits");
      }
      j = static_cast<int>(m.names.size());
      m.names.push_back(uj->name);
      m.lower.conservativeResize(j + 1);
      m.upper.conservativeResize(j + 1);
      m.lower[j] = uj->limits->lower;
      m.upper[j] = uj->limits->upper;
    }
    m.joint_index.push_back(j);
    frame_of[seg.getName()] = static_cast<int>(s) + 1;
    joints_before.push_back(joints_before.back() + (j >= 0 ? 1 : 0));
    length.push_back(length.back() + seg.pose(0.0).p.Norm());
  }
  const auto n = static_cast<Eigen::Index>(m.names.size());
  for (const Box& box : boxes) {
    if (!(box.half_extents.array() > 0.0).all() || !box.half_extents.allFinite() ||
        !box.pose.matrix().allFinite()) {
      throw std::invalid_argument("box '" + box.name + "' needs finite half extents > 0");
    }
  }
  m.boxes = std::move(boxes);

  // Capsules of every link fixed to a chain frame.
  for (const auto& [name, link] : model.links_) {
    Eigen::Isometry3d to_frame = Eigen::Isometry3d::Identity();
    auto up = link;
    bool fixed = true;
    while (up && !frame_of.count(up->name)) {
      const auto pj = up->parent_joint;
      if (!pj || pj->type != urdf::Joint::FIXED) {
        fixed = false;
        break;
      }
      to_frame = jointOrigin(*pj) * to_frame;
      up = up->getParent();
    }
    if (!fixed || !up) continue;
    const int f = frame_of.at(up->name);
    for (const auto& col : link->collision_array) {
      if (!col || !col->geometry) continue;
      const Eigen::Isometry3d t = to_frame * toEigen(col->origin);
      Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
      double r = 0.0;
      switch (col->geometry->type) {
        case urdf::Geometry::CYLINDER: {
          const auto& cyl = static_cast<const urdf::Cylinder&>(*col->geometry);
          a.z() = -0.5 * cyl.length;
          b.z() = 0.5 * cyl.length;
          r = cyl.radius;
          break;
        }
        case urdf::Geometry::BOX: {
          const auto& bx = static_cast<const urdf::Box&>(*col->geometry);
          Eigen::Vector3d h(0.5 * bx.dim.x, 0.5 * bx.dim.y, 0.5 * bx.dim.z);
          Eigen::Index axis = 0;
          h.maxCoeff(&axis);
          a[axis] = -h[axis];
          b[axis] = h[axis];
          h[axis] = 0.0;
          r = h.norm();
          break;
        }
        case urdf::Geometry::SPHERE:
          r = static_cast<const urdf::Sphere&>(*col->geometry).radius;
          break;
        default:
          throw std::invalid_argument("link '" + name +
                                      "': mesh collision shapes are not supported (use "
                                      "cylinders, boxes or spheres)");
      }
      const Eigen::Isometry3d link_to_frame = to_frame;
      m.capsules.push_back(
          {name, link_to_frame.inverse() * (t * a), link_to_frame.inverse() * (t * b), r});
      m.frame.push_back(f);
      m.fa.push_back(t * a);
      m.fb.push_back(t * b);
    }
  }

  // Rotation bound: joint j (axis through the origin of the frame after its segment) moves a
  // point of a capsule on frame f by at most |dq_j| times its distance from that origin, which
  // the chain's joint-origin distances plus the capsule's extent bound.
  const auto capsule_rate = [&](size_t c) {
    Eigen::VectorXd row = Eigen::VectorXd::Zero(n);
    const int f = m.frame[c];
    const double extent = std::max(m.fa[c].norm(), m.fb[c].norm()) + m.capsules[c].radius;
    for (int s = 0; s + 1 <= f; ++s) {
      const int j = m.joint_index[static_cast<size_t>(s)];
      if (j >= 0)
        row[j] = length[static_cast<size_t>(f)] - length[static_cast<size_t>(s) + 1] + extent;
    }
    return row;
  };
  std::vector<Eigen::VectorXd> rates;
  for (size_t c = 0; c < m.capsules.size(); ++c) {
    rates.push_back(capsule_rate(c));
    if (joints_before[static_cast<size_t>(m.frame[c])] == 0) continue;  // static link
    for (size_t bx = 0; bx < m.boxes.size(); ++bx) {
      m.pairs.push_back({static_cast<int>(c), static_cast<int>(bx), -1});
    }
  }
  if (self_collision) {
    for (size_t c = 0; c < m.capsules.size(); ++c) {
      for (size_t o = 0; o < m.capsules.size(); ++o) {
        const int gap = joints_before[static_cast<size_t>(m.frame[c])] -
                        joints_before[static_cast<size_t>(m.frame[o])];
        if (gap >= kSelfJointGap) m.pairs.push_back({static_cast<int>(c), -1, static_cast<int>(o)});
      }
    }
  }
  m.rate.resize(static_cast<Eigen::Index>(m.pairs.size()), n);
  for (size_t k = 0; k < m.pairs.size(); ++k) {
    const Impl::Pair& p = m.pairs[k];
    Eigen::VectorXd row = rates[static_cast<size_t>(p.capsule)];
    if (p.box < 0) row += rates[static_cast<size_t>(p.other)];
    m.rate.row(static_cast<Eigen::Index>(k)) = row.transpose();
  }
}

ArmCollisionModel::~ArmCollisionModel() = default;
ArmCollisionModel::ArmCollisionModel(ArmCollisionModel&&) noexcept = default;
ArmCollisionModel& ArmCollisionModel::operator=(ArmCollisionModel&&) noexcept = default;

int ArmCollisionModel::dof() const { return static_cast<int>(impl_->names.size()); }
const std::vector<std::string>& ArmCollisionModel::jointNames() const { return impl_->names; }
const Eigen::VectorXd& ArmCollisionModel::lower() const { return impl_->lower; }
const Eigen::VectorXd& ArmCollisionModel::upper() const { return impl_->upper; }
const std::vector<Box>& ArmCollisionModel::boxes() const { return impl_->boxes; }
const std::vector<Capsule>& ArmCollisionModel::capsules() const { return impl_->capsules; }
int ArmCollisionModel::pairCount() const { return static_cast<int>(impl_->pairs.size()); }

std::vector<Capsule> ArmCollisionModel::capsulesAt(const Eigen::VectorXd& q) const {
  impl_->checkJoints(q);
  const auto f = impl_->frames(q);
  std::vector<Capsule> out = impl_->capsules;
  for (size_t c = 0; c < out.size(); ++c) {
    out[c].a = f[impl_->frame[c]] * impl_->fa[c];
    out[c].b = f[impl_->frame[c]] * impl_->fb[c];
  }
  return out;
}

Eigen::VectorXd ArmCollisionModel::pairDistances(const Eigen::VectorXd& q) const {
  impl_->checkJoints(q);
  Eigen::VectorXd d;
  impl_->distances(q, d);
  return d;
}

double ArmCollisionModel::clearance(const Eigen::VectorXd& q) const {
  const Eigen::VectorXd d = pairDistances(q);
  return d.size() ? d.minCoeff() : kInf;
}

Proximity ArmCollisionModel::nearest(const Eigen::VectorXd& q) const {
  const Eigen::VectorXd d = pairDistances(q);
  Proximity p{kInf, "", ""};
  if (d.size() == 0) return p;
  Eigen::Index k = 0;
  p.distance = d.minCoeff(&k);
  const Impl::Pair& pair = impl_->pairs[static_cast<size_t>(k)];
  p.link = impl_->capsules[static_cast<size_t>(pair.capsule)].link;
  p.object = pair.box >= 0 ? impl_->boxes[static_cast<size_t>(pair.box)].name
                           : impl_->capsules[static_cast<size_t>(pair.other)].link;
  return p;
}

bool ArmCollisionModel::motionClear(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                    double margin, double tolerance, double* fraction,
                                    int* checks) const {
  const Impl& m = *impl_;
  m.checkJoints(q0);
  m.checkJoints(q1);
  if (!(tolerance > 0.0)) throw std::invalid_argument("tolerance must be > 0");
  const Eigen::VectorXd dq = q1 - q0;
  const Eigen::VectorXd rate = m.rate * dq.cwiseAbs();
  Eigen::VectorXd d;
  double s = 0.0, last_valid = 0.0;
  int count = 0;
  bool ok = true;
  while (true) {
    m.distances(q0 + s * dq, d);
    ++count;
    if (d.size() && d.minCoeff() < margin + tolerance) {
      ok = false;
      break;
    }
    last_valid = s;
    if (s >= 1.0) break;
    double step = kInf;
    for (Eigen::Index k = 0; k < d.size(); ++k) {
      if (rate[k] > 0.0) step = std::min(step, (d[k] - margin) / rate[k]);
    }
    s = std::min(1.0, s + step);
  }
  if (fraction != nullptr) *fraction = last_valid;
  if (checks != nullptr) *checks = count;
  return ok;
}

}  // namespace harness_learning
