// HAL side of circle_diag: component, pins and the hal_stream reader.
// The only file of circdiag that includes hal.h.
#include "hal_adapter.h"

#include <hal.h>
#include <rtapi.h>
#include <sys/ipc.h>
#include <sys/shm.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace circdiag {

struct HalAdapter::Impl {
  int comp_id = -1;
  bool attached = false;
  hal_stream_t stream{};
  struct Pins {
    hal_bit_t* ok;
    hal_bit_t* result_ready;
    hal_bit_t* testing;
    hal_bit_t* unexplained;
    hal_s32_t* fault_code;
    hal_s32_t* samples;
    hal_s32_t* last_seq;
    hal_s32_t* tests;
    hal_u32_t* heartbeat;
    hal_float_t* circularity_um;
    hal_float_t* hysteresis_um;
    hal_float_t* residual_rms_um;
    hal_float_t* measured_rms_um;
    hal_float_t* noise_floor_um;
    hal_float_t* age_s;
    hal_float_t* radius_mm;
    hal_float_t* feed_mm_min;
    hal_u32_t* machine_lost;
    hal_bit_t* diameter_mode;
  }* pins = nullptr;
  struct FloatPin {
    hal_float_t* p;
  };
  std::vector<FloatPin> effect_pins, class_pins;  // pointers into HAL shared memory
};

HalAdapter::~HalAdapter() { shutdown(); }

bool HalAdapter::init(const std::string& name, const std::vector<std::string>& effect_pins,
                      const std::vector<std::string>& class_pins, std::string& error) {
  impl_ = new Impl;
  impl_->comp_id = hal_init(name.c_str());
  if (impl_->comp_id < 0) {
    error = "hal_init(" + name + ") failed (is HAL running, and is the name free?)";
    return false;
  }
  auto* P = static_cast<Impl::Pins*>(hal_malloc(sizeof(Impl::Pins)));
  if (!P) {
    error = "hal_malloc failed";
    return false;
  }
  std::memset(P, 0, sizeof *P);
  impl_->pins = P;
  const char* pfx = name.c_str();
  int comp = impl_->comp_id;
  int r = 0;
  r |= hal_pin_bit_newf(HAL_OUT, &P->ok, comp, "%s.ok", pfx);
  r |= hal_pin_bit_newf(HAL_OUT, &P->result_ready, comp, "%s.result-ready", pfx);
  r |= hal_pin_bit_newf(HAL_OUT, &P->testing, comp, "%s.testing", pfx);
  r |= hal_pin_bit_newf(HAL_OUT, &P->unexplained, comp, "%s.unexplained", pfx);
  r |= hal_pin_s32_newf(HAL_OUT, &P->fault_code, comp, "%s.fault-code", pfx);
  r |= hal_pin_s32_newf(HAL_OUT, &P->samples, comp, "%s.samples", pfx);
  r |= hal_pin_s32_newf(HAL_OUT, &P->last_seq, comp, "%s.last-test-seq", pfx);
  r |= hal_pin_s32_newf(HAL_OUT, &P->tests, comp, "%s.tests", pfx);
  r |= hal_pin_u32_newf(HAL_OUT, &P->heartbeat, comp, "%s.heartbeat", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->circularity_um, comp, "%s.circularity-um", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->hysteresis_um, comp, "%s.hysteresis-um", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->residual_rms_um, comp, "%s.residual-rms-um", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->measured_rms_um, comp, "%s.measured-rms-um", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->noise_floor_um, comp, "%s.noise-floor-um", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->age_s, comp, "%s.age-s", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->radius_mm, comp, "%s.radius-mm", pfx);
  r |= hal_pin_float_newf(HAL_OUT, &P->feed_mm_min, comp, "%s.feed-mm-min", pfx);
  r |= hal_pin_u32_newf(HAL_IN, &P->machine_lost, comp, "%s.machine-lost", pfx);
  r |= hal_pin_bit_newf(HAL_IN, &P->diameter_mode, comp, "%s.diameter-mode", pfx);
  if (r != 0) {
    error = "cannot create the " + name + ".* pins";
    return false;
  }
  auto make_floats = [&](const std::vector<std::string>& names, std::vector<Impl::FloatPin>& out) {
    for (const std::string& n : names) {
      auto** slot = static_cast<hal_float_t**>(hal_malloc(sizeof(hal_float_t*)));
      if (!slot || hal_pin_float_newf(HAL_OUT, slot, comp, "%s.%s", pfx, n.c_str()) != 0) {
        error = "cannot create pin " + name + "." + n;
        return false;
      }
      out.push_back({*slot});
    }
    return true;
  };
  if (!make_floats(effect_pins, impl_->effect_pins)) return false;
  if (!make_floats(class_pins, impl_->class_pins)) return false;
  *P->fault_code = 1;
  return true;
}

bool HalAdapter::attach(int key, std::string& error) {
  // hal_stream_attach creates the key's shared memory at header size when it
  // does not exist yet, finds no stream in it and deletes it again: a
  // circle_capture loadrt that falls into that window (TWOPASS loads
  // circle_diag first, and it retries every 0.2 s) fails with EINVAL and
  // LinuxCNC aborts. So attach only once the segment exists (uspace: RTAPI's
  // shared memory keys are System V keys), which circle_capture creates at
  // its full size.
  if (::shmget(static_cast<key_t>(key), 0, 0) < 0 && errno == ENOENT) {
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  "cannot attach to the circle_capture stream (key %d): it does not exist yet (is "
                  "circle_capture "
                  "loaded with that key?)",
                  key);
    error = msg;
    return false;
  }
  int r = hal_stream_attach(&impl_->stream, impl_->comp_id, key, "ffffffffffuu");
  if (r < 0) {
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  "cannot attach to the circle_capture stream (key %d): %s (is circle_capture "
                  "loaded with that key?)",
                  key, std::strerror(-r));
    error = msg;
    return false;
  }
  impl_->attached = true;
  return true;
}

bool HalAdapter::attached() const { return impl_ && impl_->attached; }

unsigned HalAdapter::machine_lost() const {
  return impl_ && impl_->pins ? *impl_->pins->machine_lost : 0;
}

bool HalAdapter::diameter_mode() const { return impl_ && impl_->pins && *impl_->pins->diameter_mode; }

namespace {
std::string run_halcmd(const std::string& args) {
  std::string out;
  FILE* p = ::popen(("halcmd -s " + args + " 2>/dev/null").c_str(), "r");
  if (!p) return out;
  char b[512];
  while (std::fgets(b, sizeof b, p)) out += b;
  ::pclose(p);
  return out;
}
}  // namespace

int HalAdapter::signal_writers(const std::string& pin, std::string& signal,
                               std::vector<std::string>& writer_pins) {
  writer_pins.clear();
  // "show pin P": "... P <== SIG" (or ==> / <=> for the other directions)
  std::string out = run_halcmd("show pin " + pin);
  signal.clear();
  for (const char* arrow : {"<==", "==>", "<=>"}) {
    std::size_t a = out.find(std::string(pin) + " " + arrow);
    if (a == std::string::npos) continue;
    std::size_t s = a + pin.size() + 5, e = out.find_first_of(" \t\r\n", s);
    signal = out.substr(s, e == std::string::npos ? std::string::npos : e - s);
    break;
  }
  if (signal.empty()) return -1;
  // "show sig S": one "<== PIN" (or "<=> PIN") line per writer
  out = run_halcmd("show sig " + signal);
  int writers = 0;
  for (std::size_t at = 0; (at = out.find("<=", at)) != std::string::npos; at += 2) {
    ++writers;
    const std::size_t s = out.find_first_not_of("=> \t", at + 2);
    if (s == std::string::npos) continue;
    const std::size_t e = out.find_first_of(" \t\r\n", s);
    writer_pins.push_back(out.substr(s, e == std::string::npos ? std::string::npos : e - s));
  }
  return writers;
}

void HalAdapter::ready() { hal_ready(impl_->comp_id); }

int HalAdapter::read(StreamSample* out, int max) {
  int n = 0;
  union hal_stream_data d[HAL_STREAM_MAX_PINS];
  while (n < max && hal_stream_readable(&impl_->stream)) {
    if (hal_stream_read(&impl_->stream, d, nullptr) < 0) break;
    StreamSample& s = out[n++];
    s.t = d[0].f;
    s.x_cmd = d[1].f;
    s.y_cmd = d[2].f;
    s.z_cmd = d[3].f;
    s.x_meas = d[4].f;
    s.y_meas = d[5].f;
    s.z_meas = d[6].f;
    s.x_comp = d[7].f;
    s.y_comp = d[8].f;
    s.z_comp = d[9].f;
    s.flags = d[10].u;
    s.seq = d[11].u;
  }
  return n;
}

void HalAdapter::publish(const PinValues& v) {
  Impl::Pins* P = impl_->pins;
  *P->ok = v.ok;
  *P->result_ready = v.result_ready;
  *P->testing = v.testing;
  *P->unexplained = v.unexplained;
  *P->fault_code = v.fault_code;
  *P->samples = v.samples;
  *P->last_seq = v.last_seq;
  *P->tests = v.tests;
  *P->heartbeat = v.heartbeat;
  *P->circularity_um = v.circularity_um;
  *P->hysteresis_um = v.hysteresis_um;
  *P->residual_rms_um = v.residual_rms_um;
  *P->measured_rms_um = v.measured_rms_um;
  *P->noise_floor_um = v.noise_floor_um;
  *P->age_s = v.age_s;
  *P->radius_mm = v.radius_mm;
  *P->feed_mm_min = v.feed_mm_min;
  for (std::size_t i = 0; i < impl_->effect_pins.size() && i < v.effects.size(); ++i)
    *impl_->effect_pins[i].p = v.effects[i];
  for (std::size_t i = 0; i < impl_->class_pins.size() && i < v.classes.size(); ++i)
    *impl_->class_pins[i].p = v.classes[i];
}

void HalAdapter::shutdown() {
  if (!impl_) return;
  if (impl_->comp_id >= 0) {
    if (impl_->pins) {
      *impl_->pins->ok = 0;  // never leave a stale "ok" behind
      *impl_->pins->result_ready = 0;
    }
    if (impl_->attached) hal_stream_detach(&impl_->stream);
    hal_exit(impl_->comp_id);
  }
  delete impl_;
  impl_ = nullptr;
}

}  // namespace circdiag
