// Run-time choice of a kernel: the catalogue of names, aliases and parameters, and AnyKernel, a
// std::variant over every kernel type. Hot loops std::visit it once and then run statically
// dispatched code for the concrete kernel.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "sphcore/kernels.hpp"

namespace sphcore {

/// A kernel parameter's name, default and kind (a flag is 0 or 1; otherwise a real number in
/// [minimum, maximum], the range its kernel accepts).
struct ParamSpec {
  const char* name;
  double default_value;
  bool is_flag;
  const char* description;
  double minimum = 0.0;
  double maximum = 1.0;
};

/// One entry of the catalogue.
struct KernelInfo {
  const char* name;
  std::vector<const char*> aliases;
  std::vector<ParamSpec> params;
  const char* summary;
};

/// Every kernel sphcore offers, in the order tables list them.
inline const std::vector<KernelInfo>& kernel_catalogue() {
  static const std::vector<KernelInfo> catalogue{
      {"cubic_spline_liu", {"W1"}, {}, "Liu's cubic spline, the paper's W1 (M4's shape), R = 2"},
      {"quartic_spline_efg", {"W2"}, {}, "quartic spline 1 - 6d^2 + 8d^3 - 3d^4, the paper's W2, R = 2"},
      {"exponential",
       {"W3"},
       {{"alpha", 0.3, false, "decay length in units of d_W = 2h", Exponential<double>::alpha_min,
         Exponential<double>::alpha_max},
        {"squared", 0.0, true, "use exp(-(d/alpha)^2) (Liu's book) instead of the printed exp(-d/alpha)"}},
       "exponential exp(-d/alpha), the paper's W3, R = 2"},
      {"lorentzian",
       {"W_eps", "smeared_heaviside"},
       {{"eps", 0.1, false, "width of the Lorentzian in units of d_W = 2h", Lorentzian<double>::eps_min,
         Lorentzian<double>::eps_max}},
       "truncated Lorentzian eps/(pi(eps^2+d^2)), the paper's W_eps, R = 2"},
      {"lorentzian_smooth",
       {},
       {{"eps", 0.1, false, "width of the Lorentzian in units of d_W = 2h", LorentzianSmooth<double>::eps_min,
         LorentzianSmooth<double>::eps_max}},
       "W_eps times the bump exp(-d^2/(1-d^2)): C-infinity on R^D, R = 2"},
      {"m4", {"cubic"}, {}, "Schoenberg/Monaghan cubic B-spline M4, R = 2"},
      {"m5", {"quartic"}, {}, "Schoenberg quartic B-spline M5, R = 2.5"},
      {"m6", {"quintic"}, {}, "Schoenberg quintic B-spline M6, R = 3"},
      {"wendland_c2", {}, {}, "Wendland C2 (1D: the 1D function), R = 2"},
      {"wendland_c4", {}, {}, "Wendland C4 (1D: the 1D function), R = 2"},
      {"wendland_c6", {}, {}, "Wendland C6 (1D: the 1D function), R = 2"},
      {"gaussian", {}, {}, "Gaussian exp(-q^2) truncated at q = 3, renormalised, R = 3"},
  };
  return catalogue;
}

/// Every kernel type at one scalar type, in catalogue order; AnyKernel is the float64 one.
template <class Scalar>
using KernelVariant = std::variant<CubicSplineLiu<Scalar>, QuarticSplineEFG<Scalar>, Exponential<Scalar>,
                                   Lorentzian<Scalar>, LorentzianSmooth<Scalar>, M4<Scalar>, M5<Scalar>, M6<Scalar>,
                                   Wendland<Scalar, 2>, Wendland<Scalar, 4>, Wendland<Scalar, 6>, Gaussian<Scalar>>;
using AnyKernel = KernelVariant<double>;

/// The catalogue entry for a canonical name or an alias; std::invalid_argument if unknown.
inline const KernelInfo& kernel_info(const std::string& name_or_alias) {
  for (const auto& info : kernel_catalogue()) {
    if (name_or_alias == info.name) return info;
    for (const char* alias : info.aliases)
      if (name_or_alias == alias) return info;
  }
  std::string known;
  for (const auto& info : kernel_catalogue()) known += (known.empty() ? "" : ", ") + std::string(info.name);
  throw std::invalid_argument("unknown kernel '" + name_or_alias + "'; known: " + known);
}

/// Builds a kernel from its name (or alias) and parameters, at scalar type Scalar (float64
/// unless asked); absent parameters take their defaults; an unknown parameter or a bad value
/// throws std::invalid_argument.
template <class Scalar = double>
KernelVariant<Scalar> make_kernel(const std::string& name_or_alias, const std::map<std::string, double>& params = {}) {
  const KernelInfo& info = kernel_info(name_or_alias);
  std::map<std::string, double> values;
  for (const auto& spec : info.params) values[spec.name] = spec.default_value;
  for (const auto& [key, value] : params) {
    if (values.find(key) == values.end())
      throw std::invalid_argument("kernel '" + std::string(info.name) + "' takes no parameter '" + key + "'");
    values[key] = value;
  }
  const std::string name = info.name;
  if (name == "cubic_spline_liu") return CubicSplineLiu<Scalar>();
  if (name == "quartic_spline_efg") return QuarticSplineEFG<Scalar>();
  if (name == "exponential") return Exponential<Scalar>(values["alpha"], values["squared"] != 0.0);
  if (name == "lorentzian") return Lorentzian<Scalar>(values["eps"]);
  if (name == "lorentzian_smooth") return LorentzianSmooth<Scalar>(values["eps"]);
  if (name == "m4") return M4<Scalar>();
  if (name == "m5") return M5<Scalar>();
  if (name == "m6") return M6<Scalar>();
  if (name == "wendland_c2") return Wendland<Scalar, 2>();
  if (name == "wendland_c4") return Wendland<Scalar, 4>();
  if (name == "wendland_c6") return Wendland<Scalar, 6>();
  return Gaussian<Scalar>();
}

/// The same kernel (name and parameters) at another scalar type, for example float32 for
/// single-precision sums.
template <class Scalar, class Other>
KernelVariant<Scalar> kernel_as(const KernelVariant<Other>& kernel) {
  return std::visit(
      [](const auto& k) {
        std::map<std::string, double> params;
        for (const auto& p : k.params()) params[p.name] = p.value;
        return make_kernel<Scalar>(std::decay_t<decltype(k)>::name, params);
      },
      kernel);
}

/// Canonical name of the kernel held.
inline std::string kernel_name(const AnyKernel& kernel) {
  return std::visit([](const auto& k) { return std::string(std::decay_t<decltype(k)>::name); }, kernel);
}

/// Support radius, in units of h, of the kernel held.
inline double kernel_radius(const AnyKernel& kernel) {
  return std::visit([](const auto& k) { return double(k.radius()); }, kernel);
}

/// Parameters of the kernel held, in catalogue order.
inline std::vector<KernelParam> kernel_params(const AnyKernel& kernel) {
  return std::visit([](const auto& k) { return k.params(); }, kernel);
}

}  // namespace sphcore
