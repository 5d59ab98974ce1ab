// Host side of the processor-in-the-loop (PIL) test.
//
//   pil_host gen <float|fixed|short> <steps> <input.bin>  recorded input sequence (generated;
//                                                      short: the short-coefficient policy)
//   pil_host run <input.bin> <expected.bin>            the host build of the same controller
//   pil_host compare <expected.bin> <actual.bin>       bit-for-bit comparison with the target
//
// The controller, the parameters (imptrack/targets/target_params.hpp), the record path
// (imptrack/targets/record_step.hpp) and the bus path (the run-time imptrack/app/node.hpp over
// imptrack/targets/record_port.hpp) are the very sources the MCU images compile; only the
// compiler, the instruction set and the file I/O around the port differ.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "imptrack/app/axis.hpp"
#include "imptrack/app/node.hpp"
#include "imptrack/controller.hpp"
#include "imptrack/protocol/messages.hpp"
#include "imptrack/scaling.hpp"
#include "imptrack/targets/pil_format.hpp"
#include "imptrack/targets/record_port.hpp"
#include "imptrack/targets/record_step.hpp"
#include "imptrack/targets/target_params.hpp"

namespace {

namespace ih = imptrack;
namespace P = imptrack::targets::params;
constexpr std::size_t kN = P::kN;
using Input = ih::pil::InputRecord<kN>;

template <typename T>
bool read_pod(std::istream& in, T& v) {
  return static_cast<bool>(in.read(reinterpret_cast<char*>(&v), sizeof v));
}
template <typename T>
void write_pod(std::ostream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}

struct Traits {
  template <typename Value, typename Coef>
  static ih::pil::PilHeader header(ih::pil::Scalar s, std::uint32_t steps) {
    ih::pil::PilHeader h{};
    h.magic = ih::pil::kMagic;
    h.version = ih::pil::kVersion;
    h.scalar = static_cast<std::uint32_t>(s);
    h.n = P::kN;
    h.r = P::kR;
    h.steps = steps;
    if constexpr (ih::is_fixed_v<Value>)
      h.value_frac = static_cast<std::uint32_t>(Value::frac_bits);
    if constexpr (ih::is_fixed_v<Coef>) h.coef_frac = static_cast<std::uint32_t>(Coef::frac_bits);
    return h;
  }
};

// Physical signals of a tracking run with supervisor events: disabled start, bumpless enable,
// a reference step that drives the command into the negative limit (anti-windup holds), a
// position excursion into the positive limit, disable / re-enable from a non-zero applied
// command, reset, and measurement noise from a fixed-seed LCG.
struct Sample {
  std::uint32_t flags;
  double x[kN];
  double y;
  double y_r;
  double u_applied;
};

Sample physical_sample(std::uint32_t k, std::uint64_t& rng) {
  auto noise = [&rng](double amp) {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    const double unit = static_cast<double>(rng >> 11) / 9007199254740992.0;  // [0, 1)
    return amp * (2.0 * unit - 1.0);
  };
  const double t = static_cast<double>(k) / P::kRateHz;
  const double w = 2.0 * 3.14159265358979323846 * 2.0;
  Sample s{};
  s.y_r = 0.01 * std::sin(w * t);
  if (k >= 300 && k < 420) s.y_r += 0.05;
  double xp = 0.01 * std::sin(w * t - 0.1);
  // Position excursion into the positive command limit, ramped at 0.5 mm per sample so that the
  // application's rate-of-change plausibility check (1 mm per cycle) accepts it.
  if (k >= 450 && k < 640) {
    const double kk = static_cast<double>(k);
    const double ramp = k < 530 ? (kk - 450.0) / 80.0 : (k < 560 ? 1.0 : (640.0 - kk) / 80.0);
    xp -= 0.04 * ramp;
  }
  s.x[0] = xp + noise(1e-5);
  s.x[1] = 0.01 * w * std::cos(w * t - 0.1) + noise(1e-4);
  s.x[2] = 2.0e6 * std::sin(w * t + 0.3) + noise(1e3);
  s.y = s.x[0];
  if (k == 10) s.flags = ih::pil::kFlagEnable;
  if (k == 600) s.flags = ih::pil::kFlagDisable;
  if (k == 650) {
    s.flags = ih::pil::kFlagEnable;
    s.u_applied = 1.5;
  }
  if (k == 800) s.flags = ih::pil::kFlagReset;
  if (k == 810) s.flags = ih::pil::kFlagEnable;
  return s;
}

template <typename Value>
std::uint32_t word(double phys, double scale) {
  return ih::targets::to_word(ih::from_double<Value>(phys / scale));
}

template <typename Value, typename Coef>
int generate(ih::pil::Scalar scalar, const ih::Scaling<P::kN, P::kR>& sc, std::uint32_t steps,
             const char* path) {
  std::ofstream out(path, std::ios::binary);
  write_pod(out, Traits::header<Value, Coef>(scalar, steps));
  std::uint64_t rng = 20261212u;
  for (std::uint32_t k = 0; k < steps; ++k) {
    const Sample s = physical_sample(k, rng);
    Input rec{};
    rec.flags = s.flags;
    for (std::size_t j = 0; j < kN; ++j) rec.x[j] = word<Value>(s.x[j], sc.x[j]);
    rec.y = word<Value>(s.y, sc.y);
    rec.y_r = word<Value>(s.y_r, sc.y);
    rec.u_applied = word<Value>(s.u_applied, sc.u);
    // The same sample as the plant puts it on the bus.
    namespace pr = ih::protocol;
    pr::ReferenceMsg ref{};
    ref.counter = static_cast<std::uint8_t>(k % pr::kCounterModulo);
    ref.position_ref = pr::ReferenceMsg::kPositionRef.to_raw(s.y_r);
    ref.enable_request = (k >= 10 && k < 600) || (k >= 650 && k < 800) || k >= 810;
    pr::SensorMsg sen{};
    sen.counter = static_cast<std::uint8_t>(k % pr::kCounterModulo);
    sen.position = pr::SensorMsg::kPosition.to_raw(s.x[0]);
    sen.velocity = pr::SensorMsg::kVelocity.to_raw(s.x[1]);
    sen.pressure = pr::SensorMsg::kPressure.to_raw(s.x[2]);
    pr::encode(ref, rec.reference_frame);
    pr::encode(sen, rec.sensor_frame);
    if (k == 700) rec.sensor_frame[3] ^= 0x10;  // one corrupted frame: CRC check must reject it
    write_pod(out, rec);
  }
  return out ? 0 : 1;
}

template <typename Value, typename Coef>
int run(const ih::ControllerParams<Value, Coef, P::kN, P::kR>& params,
        const ih::Scaling<P::kN, P::kR>& scaling, std::istream& in, const ih::pil::PilHeader& h,
        const char* path) {
  using Ctl = ih::Controller<Value, Coef, P::kN, P::kR>;
  using Step = ih::targets::RecordStep<Ctl>;
  using Axis = ih::app::Axis<Value, Coef>;
  Ctl c;
  Ctl bus;
  if (Ctl::create(params, c) != ih::ParamCheck::kOk ||
      Ctl::create(params, bus) != ih::ParamCheck::kOk) {
    std::cerr << "pil_host: parameters rejected\n";
    return 1;
  }
  Axis axis(bus, Axis::make_gains(scaling), scaling);
  ih::targets::RecordCanPort<kN> port;
  ih::targets::RecordClock clock;
  ih::app::Node<Axis, ih::targets::RecordCanPort<kN>, ih::targets::RecordClock,
                ih::targets::kPilNodeModes>
      node(axis, port, clock, ih::targets::kPilNodeConfig);
  node.start();
  std::ofstream out(path, std::ios::binary);
  write_pod(out, h);
  for (std::uint32_t k = 0; k < h.steps; ++k) {
    Input rec{};
    if (!read_pod(in, rec)) {
      std::cerr << "pil_host: short input\n";
      return 1;
    }
    Value x[kN];
    Value y;
    Value y_r;
    ih::pil::OutputRecord r{};
    port.load(rec, r);
    Step::unpack(rec, x, y, y_r);
    Step::supervise(c, rec, x);
    const auto o = c.step(x, y, y_r);
    Step::pack(c, o, r);
    // The bus path, exactly as bus_cycle() in the image runs it.
    (void)node.drain();
    write_pod(out, r);
    clock.advance_ns(ih::targets::kRecordPeriodNs);
  }
  return out ? 0 : 1;
}

double decode(std::uint32_t w, const ih::pil::PilHeader& h) {
  if (h.scalar == static_cast<std::uint32_t>(ih::pil::Scalar::kFixed) ||
      h.scalar == static_cast<std::uint32_t>(ih::pil::Scalar::kFixedShort)) {
    return static_cast<double>(static_cast<std::int32_t>(w)) /
           std::ldexp(1.0, static_cast<int>(h.value_frac));
  }
  float f;
  std::memcpy(&f, &w, sizeof f);
  return static_cast<double>(f);
}

int compare(const char* expected_path, const char* actual_path) {
  std::ifstream e(expected_path, std::ios::binary);
  std::ifstream a(actual_path, std::ios::binary);
  ih::pil::PilHeader he{};
  ih::pil::PilHeader ha{};
  if (!read_pod(e, he) || !read_pod(a, ha)) {
    std::cerr << "compare: missing header\n";
    return 1;
  }
  if (std::memcmp(&he, &ha, sizeof he) != 0) {
    std::cerr << "compare: headers differ\n";
    return 1;
  }
  std::uint32_t mismatches = 0;
  std::uint32_t saturated = 0;
  std::uint32_t held = 0;
  std::uint32_t enabled = 0;
  std::uint32_t bus_mismatches = 0;
  std::uint32_t bus_rejected = 0;
  for (std::uint32_t k = 0; k < he.steps; ++k) {
    ih::pil::OutputRecord re{};
    ih::pil::OutputRecord ra{};
    if (!read_pod(e, re) || !read_pod(a, ra)) {
      std::cerr << "compare: output ends at step " << k << " of " << he.steps << "\n";
      return 1;
    }
    saturated += (re.status & ih::pil::kOutSaturated) ? 1u : 0u;
    held += (re.status & ih::pil::kOutHeld) && (re.status & ih::pil::kOutEnabled) ? 1u : 0u;
    enabled += (re.status & ih::pil::kOutEnabled) ? 1u : 0u;
    if (std::memcmp(re.command_frame, ra.command_frame, 8) != 0 && bus_mismatches++ < 5) {
      std::fprintf(
          stderr,
          "step %u: COMMAND frame host %02x%02x%02x%02x%02x%02x%02x%02x target "
          "%02x%02x%02x%02x%02x%02x%02x%02x\n",
          k, re.command_frame[0], re.command_frame[1], re.command_frame[2], re.command_frame[3],
          re.command_frame[4], re.command_frame[5], re.command_frame[6], re.command_frame[7],
          ra.command_frame[0], ra.command_frame[1], ra.command_frame[2], ra.command_frame[3],
          ra.command_frame[4], ra.command_frame[5], ra.command_frame[6], ra.command_frame[7]);
    }
    bool zero = true;
    for (auto b : re.command_frame) zero = zero && b == 0;
    bus_rejected += zero ? 1u : 0u;
    if (std::memcmp(&re, &ra, sizeof re) != 0) {
      if (++mismatches <= 5) {
        std::fprintf(stderr,
                     "step %u: host u=%.9g v=%.9g st=%u xc0=%.9g | target u=%.9g v=%.9g st=%u "
                     "xc0=%.9g (u bits %08x vs %08x)\n",
                     k, decode(re.u, he), decode(re.v, he), re.status, decode(re.xc0, he),
                     decode(ra.u, he), decode(ra.v, he), ra.status, decode(ra.xc0, he), re.u, ra.u);
      }
    }
  }
  std::printf(
      "steps=%u enabled=%u saturated=%u held=%u mismatches=%u bus_mismatches=%u "
      "bus_frames_rejected=%u\n",
      he.steps, enabled, saturated, held, mismatches, bus_mismatches, bus_rejected);
  if (mismatches != 0) {
    std::printf("RESULT: target output differs from the host build\n");
    return 1;
  }
  std::printf("RESULT: bit-identical\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string cmd = argc > 1 ? argv[1] : "";
  if (cmd == "gen" && argc == 5) {
    const std::string kind = argv[2];
    const auto steps = static_cast<std::uint32_t>(std::stoul(argv[3]));
    if (kind == "float") {
      return generate<float, float>(ih::pil::Scalar::kFloat, ih::Scaling<P::kN, P::kR>::identity(),
                                    steps, argv[4]);
    }
    if (kind == "fixed") {
      return generate<P::FixedValue, P::FixedCoef>(ih::pil::Scalar::kFixed, P::kFixedScaling, steps,
                                                   argv[4]);
    }
    if (kind == "short") {
      return generate<P::FixedValue, ih::ShortCoef>(ih::pil::Scalar::kFixedShort, P::kFixedScaling,
                                                    steps, argv[4]);
    }
  } else if (cmd == "run" && argc == 4) {
    std::ifstream in(argv[2], std::ios::binary);
    ih::pil::PilHeader h{};
    if (!read_pod(in, h) || h.magic != ih::pil::kMagic || h.n != P::kN || h.r != P::kR) {
      std::cerr << "pil_host: bad input header\n";
      return 1;
    }
    if (h.scalar == static_cast<std::uint32_t>(ih::pil::Scalar::kFloat)) {
      return run(P::kFloat, ih::Scaling<P::kN, P::kR>::identity(), in, h, argv[3]);
    }
    if (h.scalar == static_cast<std::uint32_t>(ih::pil::Scalar::kFixedShort)) {
      return run(P::kShort, P::kFixedScaling, in, h, argv[3]);
    }
    return run(P::kFixed, P::kFixedScaling, in, h, argv[3]);
  } else if (cmd == "compare" && argc == 4) {
    return compare(argv[2], argv[3]);
  } else if (cmd == "params") {
    std::printf("%s\n", ih::targets::kParamsName);
    return 0;
  }
  std::cerr
      << "usage: pil_host gen <float|fixed|short> <steps> <input.bin> | run <in> <expected> | "
         "compare <expected> <actual> | params\n";
  return 2;
}
