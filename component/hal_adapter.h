// The only door between circle_diag and HAL: the stream written by
// circle_capture and the circle-diag.* pins. hal.h is included by
// hal_adapter.cc alone; everything else in circle_diag is plain C++.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace circdiag {

// One sample of the circle_capture stream (see component/circle_capture.comp).
struct StreamSample {
  // circle_capture's sample: the three axes (an XY-only machine leaves Z at 0)
  double t = 0, x_cmd = 0, y_cmd = 0, z_cmd = 0, x_meas = 0, y_meas = 0, z_meas = 0;
  double x_comp = 0, y_comp = 0, z_comp = 0;  // LinuxCNC's own compensation (joint.N.backlash-filt)
  std::uint32_t flags = 0, seq = 0;
};
constexpr std::uint32_t kFlagFirst = 1, kFlagLast = 2, kFlagLost = 4;

// What circle_diag publishes each loop.
struct PinValues {
  bool ok = false, result_ready = false, testing = false;
  int fault_code = 1;
  int samples = 0;                 // samples of the last analysed test
  int last_seq = 0;                // test number (circle_capture seq) of the last handled test
  int tests = 0;                   // tests handled since start
  unsigned heartbeat = 0;          // incremented by every loop of circle_diag
  double circularity_um = 0, hysteresis_um = 0, residual_rms_um = 0, measured_rms_um = 0;
  double noise_floor_um = 0, age_s = 0, radius_mm = 0, feed_mm_min = 0;
  std::vector<double> effects;     // in the order of the names given to HalAdapter::init
  std::vector<double> classes;     // recognition outputs, same
  bool unexplained = false;
};

class HalAdapter {
 public:
  HalAdapter() = default;
  ~HalAdapter();
  HalAdapter(const HalAdapter&) = delete;
  HalAdapter& operator=(const HalAdapter&) = delete;

  // Creates the component `name` and its pins: the fixed ones and one float
  // `name.<effect_pin>` / `name.<class_pin>` per entry. Allocates; call once.
  bool init(const std::string& name, const std::vector<std::string>& effect_pins,
            const std::vector<std::string>& class_pins, std::string& error);
  // Attaches to circle_capture's stream (typestring "fffffffuu"). false
  // while the stream does not exist yet (TWOPASS loads circle_diag before
  // circle_capture): try again.
  bool attach(int key, std::string& error);
  bool attached() const;
  // circle-diag.machine-lost (input, from circle-capture.machine-lost).
  unsigned machine_lost() const;
  // circle-diag.diameter-mode (input, a lathe's: the O-sub's motion.digital-out-<DIAMETER_DOUT>,
  // on while the last test ran in G7; hal/circdiag_lathe.hal).
  bool diameter_mode() const;
  // The writers of the signal linked to pin `pin` (halcmd show pin/sig):
  // -1 when the pin is linked to no signal, else the number of writers;
  // `signal` gets the signal's name.
  static int signal_writers(const std::string& pin, std::string& signal,
                            std::vector<std::string>& writer_pins);
  void ready();
  // Reads up to `max` samples without blocking; returns how many were read.
  int read(StreamSample* out, int max);
  // Writes the pins (no allocation).
  void publish(const PinValues& v);
  void shutdown();

 private:
  struct Impl;
  Impl* impl_ = nullptr;
};

}  // namespace circdiag
