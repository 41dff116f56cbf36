#pragma once
// Byte links to the scanner: a serial tty (USB CDC-ACM, raw termios, exclusive)
// and TCP (UTM-30LX-EW, port 10940). Non-blocking; every outcome is a value.
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>

namespace slant::hokuyo {

enum class IoStatus : std::uint8_t {
  kOk,          // bytes moved (maybe 0 for a write that found no room)
  kWouldBlock,  // nothing to read now
  kInProgress,  // TCP connect still going
  kUnplugged,   // tty hung up (POLLHUP/POLLERR/EIO/ENXIO) or vanished
  kReset,       // TCP peer closed or reset the connection
  kNotPresent,  // open: no such device / connection refused
  kBusy,        // open: someone else holds the device
  kError,       // anything else; errno_value says what
};
const char* io_status_name(IoStatus s);

struct IoResult {
  IoStatus status = IoStatus::kOk;
  std::size_t bytes = 0;
  int errno_value = 0;
};

class Transport {
 public:
  virtual ~Transport() = default;
  virtual IoResult open() = 0;
  // After kInProgress: kOk once connected, kInProgress while pending.
  virtual IoResult finish_open() { return {}; }
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  // Never blocks.
  virtual IoResult read(char* buf, std::size_t cap) = 0;
  virtual IoResult write(const char* data, std::size_t n) = 0;
  // Descriptor to poll for input (-1 when closed).
  virtual int fd() const = 0;
  // "serial /dev/ttyACM0", "tcp 192.168.0.10:10940"
  virtual const std::string& name() const = 0;
};

// A link on a file descriptor, named for messages.
class DescriptorTransport : public Transport {
 public:
  bool is_open() const override { return fd_ >= 0; }
  int fd() const override { return fd_; }
  const std::string& name() const override { return name_; }

 protected:
  explicit DescriptorTransport(std::string name) : name_(std::move(name)) {}
  std::string name_;
  int fd_ = -1;
};

// Raw tty: CS8, CLOCAL, CREAD, no echo, not canonical, O_NONBLOCK, TIOCEXCL and
// flock(LOCK_EX) so no second program talks to the sensor at the same time.
class SerialTransport final : public DescriptorTransport {
 public:
  explicit SerialTransport(std::string device);
  ~SerialTransport() override;
  IoResult open() override;
  void close() override;
  IoResult read(char* buf, std::size_t cap) override;
  IoResult write(const char* data, std::size_t n) override;

 private:
  std::string device_;
};

class TcpTransport final : public DescriptorTransport {
 public:
  // host: numeric IPv4/IPv6 address or a name (resolved when opening).
  TcpTransport(std::string host, std::uint16_t port);
  ~TcpTransport() override;
  IoResult open() override;
  IoResult finish_open() override;
  void close() override;
  IoResult read(char* buf, std::size_t cap) override;
  IoResult write(const char* data, std::size_t n) override;

 private:
  std::string host_;
  std::uint16_t port_;
  bool connecting_ = false;
};

// "HOST:PORT" (IPv6 as [addr]:port). False if malformed. Port 0 ("any free port",
// for a server) only if allow_port_zero.
bool split_host_port(const std::string& text, std::string& host, std::uint16_t& port,
                     bool allow_port_zero = false);

}  // namespace slant::hokuyo
