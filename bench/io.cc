#include "bench/io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

#include "core/outcome.h"  // excerpt

namespace kinbench {
namespace {

std::string reason() { return std::strerror(errno); }

}  // namespace

std::size_t max_input_bytes() {
  if (const char* mb = std::getenv("KINBENCH_MAX_INPUT_MB")) {
    // Strictly: a value that does not parse is an error naming it, not the default.
    const std::string_view text(mb);
    double v = 0.0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || end != text.data() + text.size() || !(v > 0) || !(v <= 1e9) ||
        static_cast<std::size_t>(v * 1024 * 1024) == 0) {
      throw IoError("KINBENCH_MAX_INPUT_MB='" + excerpt(text) +
                    "' is not a number of MiB in (0, 1e9]");
    }
    return static_cast<std::size_t>(v * 1024 * 1024);
  }
  return kDefaultMaxInputBytes;
}

void write_all(int fd, std::string_view bytes, const std::string& what) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw IoError(what + ": " + (n < 0 ? reason() : std::string("nothing written")));
    done += static_cast<size_t>(n);
  }
}

void write_file_atomic(const std::string& path, std::string_view text) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(path + ": cannot write the file: " + reason());
  try {
    write_all(fd, text, path);
    if (::fsync(fd) != 0) throw IoError(path + ": " + reason());
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    const std::string why = reason();
    ::unlink(tmp.c_str());
    throw IoError(path + ": " + why);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = reason();
    ::unlink(tmp.c_str());
    throw IoError(path + ": cannot replace the file: " + why);
  }
}

void check_writable_directory(const std::string& dir) {
  // A probe file, made and removed: access(W_OK) says yes to root on a read-only file system.
  const std::string probe = dir + "/.kinbench-probe." + std::to_string(::getpid());
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) {
    // A full disk is no fault of the path: the write itself fails then (exit 1, not 2).
    if (errno == ENOSPC || errno == EDQUOT) return;
    throw IoError(dir + ": cannot create a file in it: " + reason());
  }
  ::close(fd);
  ::unlink(probe.c_str());
}

std::string read_own_file(const std::string& path) {
  return read_regular_file(path, std::numeric_limits<std::size_t>::max());
}

std::string read_regular_file(const std::string& path, std::size_t max_bytes) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw IoError(path + ": cannot open the file: " + reason());
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const std::string why = reason();
    ::close(fd);
    throw IoError(path + ": " + why);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw IoError(path + ": not a regular file (" +
                  (S_ISDIR(st.st_mode)                          ? "a directory"
                   : S_ISFIFO(st.st_mode)                       ? "a FIFO"
                   : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                                                                : "not a file") +
                  ")");
  }
  if (static_cast<std::size_t>(st.st_size) > max_bytes) {
    ::close(fd);
    throw IoError(path + ": " + std::to_string(st.st_size) + " bytes, above the limit of " +
                  std::to_string(max_bytes) + " (KINBENCH_MAX_INPUT_MB)");
  }
  std::string text;
  char buf[65536];
  while (true) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string why = reason();
      ::close(fd);
      throw IoError(path + ": cannot read the file: " + why);
    }
    if (n == 0) break;
    text.append(buf, static_cast<size_t>(n));
    if (text.size() > max_bytes) {  // it grew while we read
      ::close(fd);
      throw IoError(path + ": above the limit of " + std::to_string(max_bytes) + " bytes");
    }
  }
  ::close(fd);
  return text;
}

std::string utf8_escaped(std::string_view text) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    const auto c = static_cast<unsigned char>(text[i]);
    // The length of the sequence c starts, and the smallest code point it may encode.
    const int len = c < 0x80           ? 1
                    : (c >> 5) == 0x6  ? 2
                    : (c >> 4) == 0xE  ? 3
                    : (c >> 3) == 0x1E ? 4
                                       : 0;
    bool valid = len > 0 && i + len <= text.size();
    unsigned code = len == 1 ? c : len == 2 ? (c & 0x1Fu) : len == 3 ? (c & 0x0Fu) : (c & 0x07u);
    for (int k = 1; valid && k < len; ++k) {
      const auto cc = static_cast<unsigned char>(text[i + k]);
      valid = (cc >> 6) == 0x2;
      code = (code << 6) | (cc & 0x3Fu);
    }
    // Overlong forms, surrogates and values above U+10FFFF are not UTF-8 either.
    if (valid && len > 1) {
      const unsigned smallest = len == 2 ? 0x80 : len == 3 ? 0x800 : 0x10000;
      valid = code >= smallest && code <= 0x10FFFF && !(code >= 0xD800 && code <= 0xDFFF);
    }
    if (valid) {
      out.append(text.substr(i, len));
      i += len;
    } else {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
      ++i;
    }
  }
  return out;
}

void write_stdout(std::string_view text) {
  if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0) {
    throw IoError(std::string("standard output: ") + reason());
  }
}

}  // namespace kinbench
