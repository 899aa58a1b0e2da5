// Pinocchio's C++ rnea over N rows, the nominal and the real model, one thread:
// the reference loop of benchmarks/pinocchio_cpp.py (which compiles and runs it).
//
//   pinocchio_rnea NOMINAL.urdf REAL.urdf ROWS.bin N ARMATURE.bin REPEATS K OUT.bin
//
// ROWS.bin     N x 3n doubles, row after row: q (rad), qd (rad/s), qdd (rad/s^2), SI
// ARMATURE.bin n doubles: the rotor inertias Ia (kg m^2), set as model.armature of both
//              models (the URDF holds them only in its <kinerr> element, which Pinocchio ignores)
// OUT.bin      the first K rows' torques, K x 2n doubles (nominal, then real), N m
//
// Per row and model: tau = rnea(q, qd, qdd) (armature included: Ia qdd) + damping * qd
// + friction * sign(qd), with damping and friction as the URDF's <dynamics> gives them
// (model.damping, model.friction: kinerr's fv and fc), gravity (0, 0, -9.80665) m/s^2.
// Every row's torques are stored (N x 2n, the buffer touched before timing), as kinerr
// stores its results. The timed loop follows an untimed pass over the first rows;
// stdout: one line "seconds S" per repeat (std::chrono::steady_clock), then "checksum C".
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

static std::vector<double> read_doubles(const char *path, size_t count) {
  std::vector<double> out(count);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char *>(out.data()), static_cast<std::streamsize>(count * sizeof(double)));
  if (!in || static_cast<size_t>(in.gcount()) != count * sizeof(double)) {
    std::cerr << "pinocchio_rnea: short read of " << path << "\n";
    std::exit(3);
  }
  return out;
}

struct Loop {
  pinocchio::Model models[2];
  std::vector<pinocchio::Data> datas;
  Eigen::VectorXd damping[2], friction[2];
  int n = 0;

  void run(const double *rows, long begin, long end, double *out) {
    for (long k = begin; k < end; ++k) {
      const double *row = rows + static_cast<size_t>(k) * 3 * n;
      Eigen::Map<const Eigen::VectorXd> q(row, n), qd(row + n, n), qdd(row + 2 * n, n);
      double *dst = out + static_cast<size_t>(k) * 2 * n;
      for (int m = 0; m < 2; ++m) {
        const Eigen::VectorXd &tau = pinocchio::rnea(models[m], datas[m], q, qd, qdd);
        Eigen::Map<Eigen::VectorXd>(dst + m * n, n) =
          tau + damping[m].cwiseProduct(qd) + friction[m].cwiseProduct(qd.cwiseSign());
      }
    }
  }
};

int main(int argc, char **argv) {
  if (argc != 9) {
    std::cerr << "usage: pinocchio_rnea NOMINAL.urdf REAL.urdf ROWS.bin N ARMATURE.bin REPEATS K OUT.bin\n";
    return 2;
  }
  Loop loop;
  pinocchio::urdf::buildModel(argv[1], loop.models[0]);
  pinocchio::urdf::buildModel(argv[2], loop.models[1]);
  const long N = std::atol(argv[4]);
  const int n = loop.models[0].nv;
  loop.n = n;
  if (N < 1 || loop.models[1].nv != n || loop.models[0].nq != n || loop.models[1].nq != n) {
    std::cerr << "pinocchio_rnea: no rows, or the two models differ in size\n";
    return 3;
  }
  const std::vector<double> armature = read_doubles(argv[5], n);
  const int repeats = std::atoi(argv[6]);
  const long K = std::min<long>(std::atol(argv[7]), N);
  const std::vector<double> rows = read_doubles(argv[3], static_cast<size_t>(N) * 3 * n);
  for (int m = 0; m < 2; ++m) {
    pinocchio::Model &model = loop.models[m];
    model.gravity.linear(Eigen::Vector3d(0.0, 0.0, -9.80665));
    model.gravity.angular().setZero();
    model.armature = Eigen::Map<const Eigen::VectorXd>(armature.data(), n);
    loop.damping[m] = model.damping;
    loop.friction[m] = model.friction;
    loop.datas.emplace_back(model);
  }
  std::vector<double> out(static_cast<size_t>(N) * 2 * n, 0.0);
  loop.run(rows.data(), 0, std::min<long>(N, 10000), out.data());  // warm: caches, branch predictors
  double checksum = 0.0;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    loop.run(rows.data(), 0, N, out.data());
    const auto stop = std::chrono::steady_clock::now();
    checksum += out[static_cast<size_t>(N - 1) * 2 * n];
    std::printf("seconds %.9f\n", std::chrono::duration<double>(stop - start).count());
  }
  std::printf("checksum %.17g\n", checksum);
  std::ofstream dump(argv[8], std::ios::binary);
  dump.write(reinterpret_cast<const char *>(out.data()), static_cast<std::streamsize>(K * 2 * n * sizeof(double)));
  return dump ? 0 : 4;
}
