// `okrobot lzfse -d IN OUT` / `okrobot lzfse -e IN OUT [--lzvn|--stored]`: the project's own
// LZFSE codec on files (decoding works like Apple's `lzfse -decode`).
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/lzfse.h"
#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {

constexpr const char* kUsage =
    "usage: okrobot lzfse -d IN OUT [--max-bytes N]\n"
    "       okrobot lzfse -e IN OUT [--lzvn | --stored]\n"
    "\n"
    "Decode (-d) an LZFSE stream (blocks bvx-, bvx1, bvx2, bvxn ending with bvx$, as written by\n"
    "Apple's lzfse tool, libcompression and the Record3D app), or encode (-e) a file as one.\n"
    "\n"
    "  -d, --decode     decode IN into OUT\n"
    "  -e, --encode     encode IN into OUT; default block kind bvx2 (LZFSE)\n"
    "  --lzvn           with -e: write bvxn (LZVN) blocks instead\n"
    "  --stored         with -e: write bvx- (uncompressed) blocks instead\n"
    "  --max-bytes N    with -d: refuse output larger than N bytes (default 4294967296)\n"
    "  --help           this text\n"
    "\n"
    "Exit status: 0 ok, 1 the input is unreadable, malformed or too large, 2 bad usage.\n";

int usageError(const std::string& why) {
  std::fprintf(stderr, "okrobot lzfse: %s\n%s", why.c_str(), kUsage);
  return 2;
}

// Input bytes: the file mapped read-only when it is a regular file (no copy, nothing zeroed),
// else read with stdio (pipes, devices). Reading a 24 MB stream through istreambuf_iterator once
// took longer than decoding it.
class InputFile {
 public:
  explicit InputFile(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw Error(Code::io_error, "cannot open " + path + " for reading");
    struct stat st {};
    if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
      void* p = ::mmap(nullptr, static_cast<std::size_t>(st.st_size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
      if (p != MAP_FAILED) {
        map_ = static_cast<const std::uint8_t*>(p);
        map_size_ = static_cast<std::size_t>(st.st_size);
        ::close(fd);
        return;
      }
    }
    std::size_t n = 0;
    copy_.resize(std::size_t{1} << 16);
    for (;;) {
      if (n == copy_.size()) copy_.resize(2 * copy_.size());
      const ::ssize_t got = ::read(fd, copy_.data() + n, copy_.size() - n);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) {
        ::close(fd);
        throw Error(Code::io_error, "cannot read " + path);
      }
      if (got == 0) break;
      n += static_cast<std::size_t>(got);
    }
    ::close(fd);
    copy_.resize(n);
  }
  ~InputFile() {
    if (map_ != nullptr) ::munmap(const_cast<std::uint8_t*>(map_), map_size_);
  }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  std::span<const std::uint8_t> bytes() const {
    return map_ != nullptr ? std::span<const std::uint8_t>(map_, map_size_) : std::span<const std::uint8_t>(copy_);
  }

 private:
  const std::uint8_t* map_ = nullptr;
  std::size_t map_size_ = 0;
  std::vector<std::uint8_t> copy_;
};

void writeAll(const std::string& path, std::span<const std::uint8_t> data) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) throw Error(Code::io_error, "cannot open " + path + " for writing");
  const bool wrote = std::fwrite(data.data(), 1, data.size(), f) == data.size();
  if (std::fclose(f) != 0 || !wrote) throw Error(Code::io_error, "cannot write " + path);
}


}  // namespace

int runLzfse(const std::vector<std::string>& args) {
  enum class Mode { none, decode, encode } mode = Mode::none;
  scan::LzfseEncoding encoding = scan::LzfseEncoding::lzfse;
  bool encoding_set = false;
  std::size_t max_bytes = std::size_t{1} << 32;
  std::vector<std::string> files;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "-d" || a == "--decode" || a == "-decode") {
      if (mode == Mode::encode) return usageError("-d and -e exclude each other");
      mode = Mode::decode;
    } else if (a == "-e" || a == "--encode" || a == "-encode") {
      if (mode == Mode::decode) return usageError("-d and -e exclude each other");
      mode = Mode::encode;
    } else if (a == "--lzvn" || a == "--stored") {
      if (encoding_set) return usageError("--lzvn and --stored exclude each other");
      encoding = a == "--lzvn" ? scan::LzfseEncoding::lzvn : scan::LzfseEncoding::stored;
      encoding_set = true;
    } else if (a == "--max-bytes") {
      if (i + 1 >= args.size()) return usageError("--max-bytes needs a value");
      const std::string& v = args[++i];
      try {
        std::size_t used = 0;
        max_bytes = std::stoull(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
      } catch (const std::exception&) {
        return usageError("--max-bytes expects a byte count, got '" + v + "'");
      }
    } else if (!a.empty() && a[0] == '-' && a != "-") {
      return usageError("unknown flag " + a);
    } else {
      files.push_back(a);
    }
  }
  if (mode == Mode::none) return usageError("say -d (decode) or -e (encode)");
  if (files.size() != 2) return usageError("expected IN and OUT file names");
  if (mode == Mode::decode && encoding_set) return usageError("--lzvn/--stored only apply to -e");
  try {
    const InputFile input(files[0]);
    const std::span<const std::uint8_t> in = input.bytes();
    if (mode == Mode::decode) {
      // Sized by the stream's own (checked) block sizes; left uninitialized, the decoder
      // writes every byte.
      const std::size_t size = scan::lzfseDecodedSize(in, max_bytes);
      const std::unique_ptr<std::uint8_t[]> out(new std::uint8_t[size == 0 ? 1 : size]);
      const std::size_t got = scan::lzfseDecode(in, {out.get(), size});
      writeAll(files[1], {out.get(), got});
    } else {
      writeAll(files[1], scan::lzfseEncode(in, encoding));
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot lzfse: %s: %s (%s)\n", files[0].c_str(), e.what(), std::string(codeName(e.code())).c_str());
    return 1;
  }
  return 0;
}

}  // namespace okrobot::cli
