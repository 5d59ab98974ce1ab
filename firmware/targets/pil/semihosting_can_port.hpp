// The PIL image's CAN port: a hal::CanPort whose frames come from a recorded input file on the
// host and whose COMMAND frames go back to an output file, through Arm semihosting. The frame
// staging is targets::RecordCanPort (record_port.hpp), the very code the host reference runs;
// this class adds the file I/O around it, outside the control cycle:
//   open(header)   opens pil_input.bin / pil_output.bin in the emulator's working directory,
//                  reads the input header and writes it to the output;
//   next()         reads the next input record and stages its REFERENCE and SENSOR frames for
//                  receive(); the output record's COMMAND field is cleared;
//   commit()       writes the output record (the record path's fields and the COMMAND sent);
//   finish()       closes both files.
// A board replaces this class by its CAN peripheral (firmware/targets/board/board_port.hpp).
#pragma once

#include <cstddef>
#include <cstdint>

#include "imptrack/hal/can.hpp"
#include "imptrack/hal/semihosting.hpp"
#include "imptrack/targets/pil_format.hpp"
#include "imptrack/targets/record_port.hpp"

namespace imptrack::targets {

template <std::size_t N>
class SemihostingCanPort {
 public:
  bool open(pil::PilHeader& header) noexcept {
    in_ = hal::semihosting::open("pil_input.bin", hal::semihosting::OpenMode::kReadBinary);
    out_ = hal::semihosting::open("pil_output.bin", hal::semihosting::OpenMode::kWriteBinary);
    if (in_ < 0 || out_ < 0) return false;
    if (!hal::semihosting::read(in_, &header, sizeof header)) return false;
    return hal::semihosting::write(out_, &header, sizeof header);
  }

  bool next() noexcept {
    if (!hal::semihosting::read(in_, &input_, sizeof input_)) return false;
    frames_.load(input_, output_);
    return true;
  }

  bool commit() noexcept { return hal::semihosting::write(out_, &output_, sizeof output_); }

  void finish() noexcept {
    hal::semihosting::close(in_);
    hal::semihosting::close(out_);
  }

  // The record being processed (the record path reads and writes it directly).
  const pil::InputRecord<N>& input() const noexcept { return input_; }
  pil::OutputRecord& output() noexcept { return output_; }

  // hal::CanPort
  hal::Status send(const hal::CanFrame& f) noexcept { return frames_.send(f); }
  hal::Status receive(hal::CanFrame& f, hal::RxInfo& info, std::int64_t timeout_ns) noexcept {
    return frames_.receive(f, info, timeout_ns);
  }
  const hal::CanStats& stats() const noexcept { return frames_.stats(); }
  bool is_open() const noexcept { return in_ >= 0 && out_ >= 0; }

 private:
  int in_ = -1;
  int out_ = -1;
  pil::InputRecord<N> input_{};
  pil::OutputRecord output_{};
  RecordCanPort<N> frames_{};
};

}  // namespace imptrack::targets
