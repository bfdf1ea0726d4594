// Checked file I/O for the harness and the CLI: every write, flush, sync and rename is checked,
// and a failure is an IoError naming the file and the system's reason, never a quiet success.
// Files the CLI reads must be regular files of bounded size.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace kinbench {

class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The default cap on an instance or suite file (64 MiB: a million 3-D points in JSON is about
// 60 MB); KINBENCH_MAX_INPUT_MB (a number of MiB in (0, 1e9]) overrides it. A
// KINBENCH_MAX_INPUT_MB that is set but not such a number throws IoError naming it.
inline constexpr std::size_t kDefaultMaxInputBytes = std::size_t{64} << 20;
std::size_t max_input_bytes();

// Writes every byte to `fd` (retrying EINTR and short writes); throws IoError "`what`: <reason>".
void write_all(int fd, std::string_view bytes, const std::string& what);

// Replaces `path` atomically: writes a temporary file beside it, syncs it, renames it over
// `path`. On any failure the temporary file is removed, `path` is untouched, IoError is thrown.
void write_file_atomic(const std::string& path, std::string_view text);

// Throws IoError "`dir`: cannot create a file in it: <reason>" unless a new file can be created
// in the directory `dir` (found by making one and removing it). A full disk (ENOSPC, EDQUOT)
// passes: the path is usable, and the write itself then fails.
void check_writable_directory(const std::string& dir);

// The bytes of `path`, which must be a regular file (not a directory, FIFO or device) of at
// most `max_bytes`; throws IoError "`path`: <what is wrong>".
std::string read_regular_file(const std::string& path, std::size_t max_bytes);
// The harness's own files (results CSVs, meta.json): regular files, of any size.
std::string read_own_file(const std::string& path);

// `text` as valid UTF-8 for JSON: every byte that is not part of a valid UTF-8 sequence is
// written as the four characters \xNN. Paths are bytes, and JSON strings are UTF-8.
std::string utf8_escaped(std::string_view text);

// Writes to standard output and flushes it; throws IoError when stdout fails (a full disk,
// /dev/full, a closed pipe).
void write_stdout(std::string_view text);

}  // namespace kinbench
