// What circdiag may read and write, and how much (docs/reliability.md,
// "Limits" and "Output files"). One place for every verb and component:
//  - inputs: regular files, or a pipe read with a bounded wait; never a
//    folder, device or socket; at most a stated number of bytes, checked
//    before reading (a regular file) or while reading (a pipe);
//  - outputs: only regular files, never one of the inputs, written through
//    write_file_atomic (algo/trajectory.h), which uses the checks here;
//  - limits: samples and picture pixels, each raised by an environment
//    variable the refusal names.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace circdiag {

// ---- limits ---------------------------------------------------------------

// Most samples a trajectory may hold (simulate, analyze, fit, image, replay):
// $CIRCDIAG_MAX_SAMPLES, default kDefaultMaxSamples.
constexpr std::uint64_t kDefaultMaxSamples = 4'000'000;
std::uint64_t max_samples();
// Most bytes an input file may hold: kInputBytesPerSample per allowed
// sample (raised with CIRCDIAG_MAX_SAMPLES).
constexpr std::uint64_t kInputBytesPerSample = 128;
std::uint64_t max_input_bytes();
// Most pixels (width x height) of a picture `image` decodes:
// $CIRCDIAG_MAX_PIXELS, default 4096 x 4096.
constexpr std::uint64_t kDefaultMaxPixels = 4096ull * 4096ull;
std::uint64_t max_picture_pixels();
// How long a pipe may stay silent before its read is given up:
// $CIRCDIAG_PIPE_TIMEOUT_S, default 10 s.
double pipe_timeout_s();

// "the limit of N UNIT (set CIRCDIAG_X=N to raise it)" for a refusal message.
std::string limit_text(std::uint64_t limit, const char* env_name, const char* unit = "");

// ---- inputs ---------------------------------------------------------------

// Reads the file at `path` into `text`, at most `max_bytes`. Refuses, with
// one line in `error`: a missing or unreadable file ("cannot open '...'"),
// a folder, a device, a socket, a file or stream longer than `max_bytes`, a
// pipe (FIFO, process substitution) silent for pipe_timeout_s().
bool read_input_file(const std::string& path, std::uint64_t max_bytes, std::string& text,
                     std::string& error);

// ---- outputs --------------------------------------------------------------

// Refuses (false, one line) an output that is one of the inputs (same
// device and inode, through symbolic and hard links), two outputs that are
// the same file, and an output that exists and is not a regular file
// (a folder, a device node such as /dev/null, a FIFO, a socket). Empty
// names are skipped. To call before any work, so nothing is half done.
bool check_outputs(const std::vector<std::string>& outputs, const std::vector<std::string>& inputs,
                   std::string& error);

// The file write_file_atomic replaces for `path`: `path` itself, or for a
// symbolic link the file it points to (the link stays, its target is
// replaced atomically). False with one line when that is not a regular
// file (or a missing one in an existing folder).
bool output_target(const std::string& path, std::string& target, std::string& error);

// Removes `NAME.tmp.PID` files in `folder` that a dead process of this user
// left (PID not running), for NAME ending in .json, .png, .csv, .ini, .yml,
// .txt or .tbl. Returns how many it removed.
int remove_stale_temporaries(const std::string& folder);

// The JSON text with `"files": {"plot": "<plot>"}` added as its last key,
// so that a result names the plot written with it (the plot is written
// first, the JSON last: a JSON on disk always names a whole plot of its own
// run).
std::string json_with_plot_name(const std::string& json, const std::string& plot_path);

}  // namespace circdiag
