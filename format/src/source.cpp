// Byte sources for the reader. Files are memory-mapped on POSIX so tiles are paged in on demand.
#include "source.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include "btfz/format.hpp"

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#define BTFZ_HAVE_MMAP 1
#endif

namespace btfz {
namespace {

class MemorySource : public Source {
public:
    MemorySource(const uint8_t* d, size_t n) : d_(d), n_(n) {}
    uint64_t size() const override { return n_; }
    bool read(uint64_t off, void* dst, size_t n) const override {
        if (off > n_ || n > n_ - off) return false;
        if (n) std::memcpy(dst, d_ + off, n);
        return true;
    }
    const uint8_t* view(uint64_t off, size_t n) const override {
        return (off <= n_ && n <= n_ - off) ? d_ + off : nullptr;
    }

protected:
    const uint8_t* d_;
    size_t n_;
};

class OwnedMemorySource : public MemorySource {
public:
    explicit OwnedMemorySource(std::vector<uint8_t> b) : MemorySource(nullptr, 0), b_(std::move(b)) {
        d_ = b_.data();
        n_ = b_.size();
    }

private:
    std::vector<uint8_t> b_;
};

class CallbackSource : public Source {
public:
    CallbackSource(ReadCallback r, uint64_t n) : r_(std::move(r)), n_(n) {}
    uint64_t size() const override { return n_; }
    bool read(uint64_t off, void* dst, size_t n) const override {
        if (off > n_ || n > n_ - off) return false;
        return n == 0 || r_(off, dst, n) == n;
    }

private:
    ReadCallback r_;
    uint64_t n_;
};

#ifdef BTFZ_HAVE_MMAP
class MappedSource : public MemorySource {
public:
    MappedSource(void* p, size_t n) : MemorySource(static_cast<const uint8_t*>(p), n), p_(p), n_(n) {}
    ~MappedSource() override { munmap(p_, n_); }

private:
    void* p_;
    size_t n_;
};
#endif

}  // namespace

std::unique_ptr<Source> memory_source(const uint8_t* data, size_t size) {
    return std::make_unique<MemorySource>(data, size);
}
std::unique_ptr<Source> callback_source(ReadCallback read, uint64_t size) {
    return std::make_unique<CallbackSource>(std::move(read), size);
}

std::unique_ptr<Source> open_file_source(const std::string& path) {
#ifdef BTFZ_HAVE_MMAP
    // O_NONBLOCK: opening a FIFO must not wait for a writer; it is then refused as not regular.
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);
    if (fd < 0) throw IoError("cannot open " + path + ": " + std::strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        throw IoError("cannot read " + path + ": not a regular file");
    }
    const size_t n = size_t(st.st_size);
    if (n > 0) {
        void* p = mmap(nullptr, n, PROT_READ, MAP_PRIVATE, fd, 0);
        ::close(fd);
        if (p != MAP_FAILED) return std::make_unique<MappedSource>(p, n);
    } else {
        ::close(fd);
        return std::make_unique<OwnedMemorySource>(std::vector<uint8_t>{});
    }
#endif
    // No mmap (or it failed): read the whole file.
    std::ifstream f(path, std::ios::binary);
    if (!f) throw IoError("cannot open " + path);
    std::vector<uint8_t> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    if (f.bad()) throw IoError("cannot read " + path);
    return std::make_unique<OwnedMemorySource>(std::move(b));
}

}  // namespace btfz
