// Pinocchio -> CasADi bridge of taskdsl.
//
// The PyPI wheels of Pinocchio lack the Python module `pinocchio.casadi`, but they ship the
// C++ headers of Pinocchio's casadi autodiff. This small program uses them: it reads a model
// written from Python by `pinocchio.Model.saveToBinary(path)`, casts it to casadi::SX, runs
// Pinocchio's algorithms on a symbolic q and saves the results as casadi Functions, which
// Python loads with `casadi.Function.load`.
//
// Usage: pinocchio_bridge MODEL.bin OUTPUT_DIR
//
// Writes into OUTPUT_DIR (which must exist):
//   frame_<i>.casadi    q (nq x 1) -> (p (3x1), R (3x3), J (6 x nv)) of Pinocchio frame i:
//                       world position, world_R_frame, Jacobian in LOCAL_WORLD_ALIGNED with
//                       rows [linear; angular]; one file per frame of the model
//   gravity.casadi      q -> g(q) (nv x 1), rnea with zero velocity and acceleration
//   mass_matrix.casadi  q -> M(q) (nv x nv), crba (includes model.armature), symmetrized
// Exit status 0 on success; 1 with a message on stderr otherwise.
//
// Built and cached by taskdsl/model/bridge.py, which holds the compiler flags.

// The casadi autodiff header must come before any other Pinocchio header: it specializes
// Eigen's NumTraits for casadi::SX, which the algorithms below instantiate.
#include <pinocchio/autodiff/casadi.hpp>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <casadi/casadi.hpp>

#include <exception>
#include <iostream>
#include <string>

namespace {

using SX = casadi::SX;
using ADModel = pinocchio::ModelTpl<SX>;
using ADData = pinocchio::DataTpl<SX>;

template <typename Derived>
SX to_sx(const Eigen::MatrixBase<Derived>& m) {
  SX out;
  pinocchio::casadi::copy(m, out);
  return out;
}

int run(const std::string& model_path, const std::string& out_dir) {
  pinocchio::Model model;
  model.loadFromBinary(model_path);
  if (model.nq != model.nv) {
    std::cerr << "pinocchio_bridge: nq (" << model.nq << ") != nv (" << model.nv
              << "): only revolute and prismatic joints are supported\n";
    return 1;
  }

  ADModel ad_model = model.cast<SX>();
  ADData ad_data(ad_model);

  const SX q = SX::sym("q", model.nq);
  ADModel::ConfigVectorType q_ad(model.nq);
  for (int i = 0; i < model.nq; ++i) q_ad[i] = q(i);

  // Kinematics of every frame from one forward pass; each saved Function keeps only the
  // part of the expression graph its outputs depend on.
  pinocchio::computeJointJacobians(ad_model, ad_data, q_ad);
  pinocchio::updateFramePlacements(ad_model, ad_data);
  for (pinocchio::FrameIndex i = 0; i < static_cast<pinocchio::FrameIndex>(model.nframes); ++i) {
    ADData::Matrix6x J(6, model.nv);
    J.setZero();
    pinocchio::getFrameJacobian(ad_model, ad_data, i, pinocchio::LOCAL_WORLD_ALIGNED, J);
    const auto& oMf = ad_data.oMf[i];
    const std::string name = "frame_" + std::to_string(i);
    casadi::Function f(name, {q},
                       {to_sx(oMf.translation()), to_sx(oMf.rotation()), to_sx(J)},
                       {"q"}, {"p", "R", "J"});
    f.save(out_dir + "/" + name + ".casadi");
  }

  // Generalized gravity: rnea with zero velocity and acceleration.
  ADModel::TangentVectorType zero = ADModel::TangentVectorType::Zero(model.nv);
  pinocchio::rnea(ad_model, ad_data, q_ad, zero, zero);
  casadi::Function g("gravity", {q}, {to_sx(ad_data.tau)}, {"q"}, {"g"});
  g.save(out_dir + "/gravity.casadi");

  // crba fills the upper triangle only.
  pinocchio::crba(ad_model, ad_data, q_ad, pinocchio::Convention::WORLD);
  ADData::MatrixXs M = ad_data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  casadi::Function mm("mass_matrix", {q}, {to_sx(M)}, {"q"}, {"M"});
  mm.save(out_dir + "/mass_matrix.casadi");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: pinocchio_bridge MODEL.bin OUTPUT_DIR\n";
    return 1;
  }
  try {
    return run(argv[1], argv[2]);
  } catch (const std::exception& e) {
    std::cerr << "pinocchio_bridge: " << e.what() << "\n";
    return 1;
  }
}
