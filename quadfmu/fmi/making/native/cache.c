/*
 * cache.c -- the standalone FMUs' interpreter cache (cache.h), POSIX.
 *
 * The rules (docs/interop.md, "Standalone FMUs"):
 *   - the cache is per user: $XDG_CACHE_HOME, else $HOME/.cache, else the password database's
 *     home/.cache (missing folders of it are created 0700).  There is no shared fallback.
 *   - every folder from / down to that base is owned by root or by the user and is not
 *     writable by group or others unless sticky (as /tmp is); <base>/quadfmu and everything
 *     under it is the user's own, mode 0700 (tightened if it only had read bits for others;
 *     never used if another user owns it or others can write to it), no symbolic links;
 *   - every file is read and its SHA-256 compared with python.cfg's before anything is
 *     loaded; a missing, truncated or changed file is copied again from the FMU (one note);
 *   - a file is written under a temporary name in its own folder, fsync'd, then renamed over
 *     its name, so a reader never maps a partial copy; a new cache folder is filled under a
 *     mkdtemp name and renamed whole; whatever fails, what was written is removed;
 *   - when the cache cannot be used (none, untrusted, noexec, read-only and damaged or empty,
 *     full), the bundle goes into a private mkdtemp folder (0700) in $TMPDIR, /tmp, /var/tmp or
 *     /dev/shm (the first trusted one not mounted noexec), removed at exit, and the note says
 *     why the cache was not used, with the operating system's reason and the paths.
 * The Windows and macOS FMUs carry no bundled interpreter (pystart.c starts an installed
 * Python there), so this unit compiles to nothing on Windows and macOS.
 *
 * SPDX-License-Identifier: MIT
 */
#if !defined(_WIN32) && !defined(__APPLE__)
#define _GNU_SOURCE
#include "cache.h"
#include "qfmu_platform.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pwd.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wformat-truncation" /* messages and paths are cut at their buffers */
#endif

static char reason[2048]; /* why the last step failed */
#define say(...) snprintf(reason, sizeof reason, __VA_ARGS__) /* a printf format and its values */

/* ---- SHA-256 (FIPS 180-4) ---------------------------------------------------------------- */
typedef struct {
    uint32_t h[8];
    uint64_t length;
    unsigned char block[64];
    size_t used;
} sha256;

static const uint32_t K256[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
};

#define ROR32(x, n) (((x) >> (n)) | ((x) << (32 - (n))))

static void sha256_block(sha256* s, const unsigned char* p)
{
    uint32_t w[64];
    for (int i = 0; i < 16; ++i)
        w[i] = (uint32_t)p[4 * i] << 24 | (uint32_t)p[4 * i + 1] << 16 | (uint32_t)p[4 * i + 2] << 8 | p[4 * i + 3];
    for (int i = 16; i < 64; ++i) {
        uint32_t s0 = ROR32(w[i - 15], 7) ^ ROR32(w[i - 15], 18) ^ (w[i - 15] >> 3);
        uint32_t s1 = ROR32(w[i - 2], 17) ^ ROR32(w[i - 2], 19) ^ (w[i - 2] >> 10);
        w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    uint32_t a = s->h[0], b = s->h[1], c = s->h[2], d = s->h[3], e = s->h[4], f = s->h[5], g = s->h[6],
             h = s->h[7];
    for (int i = 0; i < 64; ++i) {
        uint32_t t1 = h + (ROR32(e, 6) ^ ROR32(e, 11) ^ ROR32(e, 25)) + ((e & f) ^ (~e & g)) + K256[i] + w[i];
        uint32_t t2 = (ROR32(a, 2) ^ ROR32(a, 13) ^ ROR32(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
        h = g;
        g = f;
        f = e;
        e = d + t1;
        d = c;
        c = b;
        b = a;
        a = t1 + t2;
    }
    s->h[0] += a;
    s->h[1] += b;
    s->h[2] += c;
    s->h[3] += d;
    s->h[4] += e;
    s->h[5] += f;
    s->h[6] += g;
    s->h[7] += h;
}

/* The same blocks with the x86 SHA extensions (Intel SHA-NI: most x86-64 processors since 2017,
 * ~6 times the plain routine's speed), when the processor has them: the cache's check hashes
 * every file of the bundle on the first instantiate of each process. */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <cpuid.h>
#include <immintrin.h>
#define QFMU_SHA_NI 1

__attribute__((target("sha,sse4.1,ssse3"))) static void sha256_blocks_ni(uint32_t h[8], const unsigned char* p,
                                                                            size_t blocks)
{
    const __m128i order = _mm_set_epi64x(0x0c0d0e0f08090a0bLL, 0x0405060700010203LL); /* big-endian words */
    __m128i t = _mm_shuffle_epi32(_mm_loadu_si128((const __m128i*)&h[0]), 0xB1);     /* CDAB */
    __m128i s1 = _mm_shuffle_epi32(_mm_loadu_si128((const __m128i*)&h[4]), 0x1B);    /* EFGH */
    __m128i s0 = _mm_alignr_epi8(t, s1, 8);                                           /* ABEF */
    s1 = _mm_blend_epi16(s1, t, 0xF0);                                                /* CDGH */
    for (; blocks; --blocks, p += 64) {
        __m128i abef = s0, cdgh = s1, w[16];
        for (int i = 0; i < 16; ++i) {
            if (i < 4)
                w[i] = _mm_shuffle_epi8(_mm_loadu_si128((const __m128i*)(p + 16 * i)), order);
            else /* W[t] = s1(W[t-2]) + W[t-7] + s0(W[t-15]) + W[t-16], four at a time */
                w[i] = _mm_sha256msg2_epu32(_mm_add_epi32(_mm_sha256msg1_epu32(w[i - 4], w[i - 3]),
                                                          _mm_alignr_epi8(w[i - 1], w[i - 2], 4)),
                                            w[i - 1]);
            __m128i m = _mm_add_epi32(w[i], _mm_loadu_si128((const __m128i*)&K256[4 * i]));
            s1 = _mm_sha256rnds2_epu32(s1, s0, m);
            s0 = _mm_sha256rnds2_epu32(s0, s1, _mm_shuffle_epi32(m, 0x0E));
        }
        s0 = _mm_add_epi32(s0, abef);
        s1 = _mm_add_epi32(s1, cdgh);
    }
    t = _mm_shuffle_epi32(s0, 0x1B);                                    /* FEBA */
    s1 = _mm_shuffle_epi32(s1, 0xB1);                                   /* DCHG */
    _mm_storeu_si128((__m128i*)&h[0], _mm_blend_epi16(t, s1, 0xF0));    /* DCBA */
    _mm_storeu_si128((__m128i*)&h[4], _mm_alignr_epi8(s1, t, 8));       /* HGFE */
}

/* Whether this processor has SHA-NI, SSE4.1 and SSSE3 (asked once); QFMU_SHA256_PLAIN set in
 * the environment keeps the plain routine (to compare the two: tests/interop/test_cache.py). */
static int sha_ni(void)
{
    static int known = -1;
    if (known < 0) {
        unsigned a, b, c, d;
        int basic = __get_cpuid(1, &a, &b, &c, &d) && (c & (1u << 19)) && (c & (1u << 9));
        known = !getenv("QFMU_SHA256_PLAIN") && basic && __get_cpuid_count(7, 0, &a, &b, &c, &d) &&
                (b & (1u << 29));
    }
    return known;
}
#endif

/* n whole blocks of p. */
static void sha256_blocks(sha256* s, const unsigned char* p, size_t n)
{
#ifdef QFMU_SHA_NI
    if (sha_ni()) {
        sha256_blocks_ni(s->h, p, n);
        return;
    }
#endif
    for (; n; --n, p += 64) sha256_block(s, p);
}

static void sha256_init(sha256* s)
{
    static const uint32_t h0[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
    memcpy(s->h, h0, sizeof h0);
    s->length = 0;
    s->used = 0;
}

static void sha256_update(sha256* s, const unsigned char* data, size_t n)
{
    s->length += n;
    if (s->used) {
        size_t take = 64 - s->used < n ? 64 - s->used : n;
        memcpy(s->block + s->used, data, take);
        s->used += take;
        data += take;
        n -= take;
        if (s->used < 64) return;
        sha256_blocks(s, s->block, 1);
        s->used = 0;
    }
    sha256_blocks(s, data, n / 64);
    data += n - n % 64;
    n %= 64;
    memcpy(s->block, data, n);
    s->used = n;
}

static void sha256_hex(sha256* s, char out[65])
{
    uint64_t bits = s->length * 8;
    unsigned char pad[72] = {0x80};
    size_t padding = (s->used < 56 ? 56 : 120) - s->used;
    for (int i = 0; i < 8; ++i) pad[padding + (size_t)i] = (unsigned char)(bits >> (56 - 8 * i));
    sha256_update(s, pad, padding + 8);
    for (int i = 0; i < 8; ++i) snprintf(out + 8 * i, 9, "%08x", s->h[i]);
}

/* ---- files and folders ------------------------------------------------------------------- */
/* "<64 hex> <name>": the digest (lower case) and the name, or 0. */
static int parse_entry(const char* entry, char hex[65], const char** name)
{
    for (int i = 0; i < 64; ++i) {
        char c = entry[i];
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return 0;
        hex[i] = c;
    }
    hex[64] = '\0';
    if (entry[64] != ' ' || !entry[65] || entry[65] == '/' || strstr(entry + 65, "..")) return 0;
    *name = entry + 65;
    return 1;
}

static int write_all(int fd, const unsigned char* p, size_t n)
{
    while (n) {
        ssize_t w = write(fd, p, n);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) {
            if (w == 0) errno = EIO;
            return 0;
        }
        p += w;
        n -= (size_t)w;
    }
    return 1;
}

/* Read fd to its end, hashing (and copying to out, if out >= 0).  1; 0 if reading failed, -1
 * if writing did (with errno). */
static int hash_fd(int in, int out, char hex[65])
{
    static unsigned char buf[1 << 16];
    sha256 s;
    sha256_init(&s);
    for (;;) {
        ssize_t n = read(in, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return 0;
        if (n == 0) break;
        sha256_update(&s, buf, (size_t)n);
        if (out >= 0 && !write_all(out, buf, (size_t)n)) return -1;
    }
    sha256_hex(&s, hex);
    return 1;
}

static void fsync_dir(const char* path)
{
    int fd = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        fsync(fd);
        close(fd);
    }
}

/* The folder at path is the user's own, mode 0700 (created so if create and missing). */
static int own_folder(const char* path, int create)
{
    if (create && mkdir(path, 0700) != 0 && errno != EEXIST) {
        say("cannot create %s: %s", path, strerror(errno));
        return 0;
    }
    int fd = open(path, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        say("cannot open the folder %s: %s", path,
            errno == ELOOP || errno == ENOTDIR ? "it is a symbolic link or not a folder" : strerror(errno));
        return 0;
    }
    struct stat st;
    int ok = fstat(fd, &st) == 0;
    if (!ok) {
        say("cannot stat %s: %s", path, strerror(errno));
    } else if (st.st_uid != geteuid()) {
        say("%s is owned by uid %u, not by this user (uid %u): it is never used", path, (unsigned)st.st_uid,
            (unsigned)geteuid());
        ok = 0;
    } else if (st.st_mode & 022) {
        say("%s is writable by others (mode %04o): it is never used", path, (unsigned)(st.st_mode & 07777));
        ok = 0;
    } else if (st.st_mode & 077) {
        fchmod(fd, 0700); /* ours and read-only for others (an older cache): made private */
    }
    close(fd);
    return ok;
}

static int trusted_folder(const char* at)
{
    struct stat st;
    if (lstat(at, &st) != 0) {
        say("cannot stat %s: %s", at, strerror(errno));
        return 0;
    }
    if (st.st_uid != 0 && st.st_uid != geteuid()) {
        say("%s is owned by uid %u, neither root nor this user (uid %u): the cache under it is never used", at,
            (unsigned)st.st_uid, (unsigned)geteuid());
        return 0;
    }
    if ((st.st_mode & 022) && !(st.st_mode & S_ISVTX)) {
        say("%s is writable by others (mode %04o) and not sticky: the cache under it is never used", at,
            (unsigned)(st.st_mode & 07777));
        return 0;
    }
    return 1;
}

/* Every folder of the resolved path, from /, is owned by root or the user and not writable by
 * others unless sticky (then nobody else can rename or remove what the user has in it). */
static int trusted_path(const char* path)
{
    char real[PATH_MAX];
    if (!realpath(path, real)) {
        say("cannot resolve %s: %s", path, strerror(errno));
        return 0;
    }
    if (!trusted_folder("/")) return 0;
    for (char* p = real + 1;; ++p)
        if (*p == '/' || *p == '\0') {
            char saved = *p;
            *p = '\0';
            int ok = !real[1] || trusted_folder(real);
            *p = saved;
            if (!ok) return 0;
            if (!saved) return 1;
        }
}

static int noexec(const char* path)
{
    struct statvfs vfs;
    if (statvfs(path, &vfs) == 0 && (vfs.f_flag & ST_NOEXEC)) {
        say("%s is on a file system mounted noexec: no library can be loaded from it", path);
        return 1;
    }
    return 0;
}

/* The folders of name's path under root, made the user's own (created if create). */
static int own_parents(const char* root, const char* name, int create)
{
    char path[QFMU_PATH_MAX + QFMU_CACHE_ENTRY];
    int r = snprintf(path, sizeof path, "%s/%s", root, name);
    if (r < 0 || (size_t)r >= sizeof path) {
        say("the path %s/%s is too long", root, name);
        return 0;
    }
    for (char* p = path + strlen(root) + 1; *p; ++p)
        if (*p == '/') {
            *p = '\0';
            int ok = own_folder(path, create);
            *p = '/';
            if (!ok) return 0;
        }
    return 1;
}

/* Copy source/name to root/name through a temporary name in the same folder, checked against
 * hex while copying, fsync'd, then renamed over root/name.  Nothing is left on failure. */
static int install(const char* source, const char* root, const char* name, const char* hex)
{
    char from[QFMU_PATH_MAX + QFMU_CACHE_ENTRY], to[QFMU_PATH_MAX + QFMU_CACHE_ENTRY],
        tmp[QFMU_PATH_MAX + QFMU_CACHE_ENTRY + 16];
    snprintf(from, sizeof from, "%s/%s", source, name);
    snprintf(to, sizeof to, "%s/%s", root, name);
    if (!own_parents(root, name, 1)) return 0;
    const char* base = strrchr(to, '/') + 1;
    snprintf(tmp, sizeof tmp, "%.*s.%s.XXXXXX", (int)(base - to), to, base);
    int in = open(from, O_RDONLY | O_CLOEXEC);
    if (in < 0) {
        say("cannot read the FMU's %s: %s", from, strerror(errno));
        return 0;
    }
    int out = mkstemp(tmp); /* 0600, O_EXCL */
    if (out < 0) {
        say("cannot write in %.*s: %s", (int)(base - to - 1), to, strerror(errno));
        close(in);
        return 0;
    }
    char got[65];
    int copied = hash_fd(in, out, got), ok = copied == 1;
    if (copied == 0) say("cannot read the FMU's %s: %s", from, strerror(errno));
    if (copied < 0) say("cannot write %s: %s", tmp, strerror(errno));
    if (ok && fsync(out) != 0) {
        say("cannot write %s: %s", tmp, strerror(errno));
        ok = 0;
    }
    if (close(out) != 0 && ok) {
        say("cannot write %s: %s", tmp, strerror(errno));
        ok = 0;
    }
    close(in);
    if (ok && strcmp(got, hex) != 0) {
        say("the FMU's %s is damaged: its SHA-256 is not the one python.cfg records (extract the FMU again)",
            from);
        ok = 0;
    }
    if (ok && rename(tmp, to) != 0) {
        say("cannot rename %s to %s: %s", tmp, to, strerror(errno));
        ok = 0;
    }
    if (!ok) unlink(tmp);
    return ok;
}

/* Whether root/name is the user's own regular file with the digest hex; else what is wrong. */
static int verified(const char* root, const char* name, const char* hex, char* what, size_t size)
{
    char path[QFMU_PATH_MAX + QFMU_CACHE_ENTRY];
    snprintf(path, sizeof path, "%s/%s", root, name);
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        snprintf(what, size, "%s %s", name, errno == ENOENT ? "is missing" : strerror(errno));
        return 0;
    }
    struct stat st;
    char got[65];
    int ok = 0;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) snprintf(what, size, "%s is not a file", name);
    else if (st.st_uid != geteuid()) snprintf(what, size, "%s is owned by uid %u", name, (unsigned)st.st_uid);
    else if (st.st_mode & 022) snprintf(what, size, "%s is writable by others", name);
    else if (hash_fd(fd, -1, got) != 1) snprintf(what, size, "%s cannot be read: %s", name, strerror(errno));
    else if (strcmp(got, hex) != 0) snprintf(what, size, "%s is truncated or changed (its SHA-256 differs)", name);
    else ok = 1;
    close(fd);
    return ok;
}

/* Remove what fill wrote under root (files, then their folders, deepest first), and root. */
static void remove_tree(const char* root, char (*files)[QFMU_CACHE_ENTRY], int nfiles)
{
    char hex[65];
    const char* name;
    for (int i = nfiles - 1; i >= 0; --i) {
        if (!parse_entry(files[i], hex, &name)) continue;
        char path[QFMU_PATH_MAX + QFMU_CACHE_ENTRY];
        snprintf(path, sizeof path, "%s/%s", root, name);
        unlink(path);
        for (char* s = strrchr(path, '/'); s && s > path + strlen(root); s = strrchr(path, '/')) {
            *s = '\0';
            rmdir(path); /* fails while another file is still in it */
        }
    }
    rmdir(root);
}

static int fill(const char* source, const char* root, char (*files)[QFMU_CACHE_ENTRY], int nfiles)
{
    char hex[65];
    const char* name;
    for (int i = 0; i < nfiles; ++i) {
        if (!parse_entry(files[i], hex, &name)) {
            say("python.cfg's file=%s is not '<sha256> <path>' (the FMU is damaged: build it again)", files[i]);
            return 0;
        }
        if (!install(source, root, name, hex)) return 0;
    }
    fsync_dir(root);
    return 1;
}

/* ---- the per-user cache ------------------------------------------------------------------ */
static int user_base(char* out, size_t size)
{
    const char* xdg = getenv("XDG_CACHE_HOME");
    if (xdg && xdg[0] == '/') return snprintf(out, size, "%s", xdg) < (int)size;
    const char* home = getenv("HOME");
    if (!(home && home[0] == '/')) {
        struct passwd* pw = getpwuid(geteuid());
        home = pw && pw->pw_dir && pw->pw_dir[0] == '/' ? pw->pw_dir : NULL;
    }
    if (!home) {
        say("no per-user cache folder: XDG_CACHE_HOME and HOME are unset and the password database has no home");
        return 0;
    }
    if (!qfmu_is_dir(home)) {
        say("no per-user cache folder: the home %s is not a folder", home);
        return 0;
    }
    return snprintf(out, size, "%s/.cache", home) < (int)size;
}

/* The base folder, its missing folders created 0700, then trusted. */
static int make_base(char* base)
{
    for (char* p = base + 1;; ++p)
        if (*p == '/' || *p == '\0') {
            char saved = *p;
            *p = '\0';
            int ok = qfmu_is_dir(base) || mkdir(base, 0700) == 0 || errno == EEXIST;
            if (!ok) say("cannot create %s: %s", base, strerror(errno));
            *p = saved;
            if (!ok) return 0;
            if (!saved) break;
        }
    return trusted_path(base);
}

static int use_cache(const char* source, const char* version, const char* digest,
                     char (*files)[QFMU_CACHE_ENTRY], int nfiles, char* out, size_t size, char* note,
                     size_t note_size)
{
    char base[QFMU_PATH_MAX], root[QFMU_PATH_MAX + 16];
    if (!user_base(base, sizeof base) || !make_base(base) || noexec(base)) return 0;
    snprintf(root, sizeof root, "%s/quadfmu", base);
    if (!own_folder(root, 1) || noexec(root)) return 0;
    snprintf(out, size, "%s/python-%s-%.16s", root, version, digest);
    struct stat st;
    if (lstat(out, &st) != 0) { /* new: filled under a temporary name, renamed whole */
        char tmp[QFMU_PATH_MAX + 64];
        snprintf(tmp, sizeof tmp, "%s/.python-%s-%.16s.XXXXXX", root, version, digest);
        if (!mkdtemp(tmp)) {
            say("cannot create a folder in %s: %s", root, strerror(errno));
            return 0;
        }
        if (!fill(source, tmp, files, nfiles)) {
            remove_tree(tmp, files, nfiles);
            return 0;
        }
        int moved = rename(tmp, out) == 0;
        int error = errno;
        if (!moved) remove_tree(tmp, files, nfiles);
        if (moved) {
            fsync_dir(root);
            return 1; /* just written, each file checked while copied */
        }
        if (error != EEXIST && error != ENOTEMPTY) {
            say("cannot rename %s to %s: %s", tmp, out, strerror(error));
            return 0;
        }
        /* another process was first: its copy is checked below as any other */
    }
    if (!own_folder(out, 0)) return 0;
    char damage[1024] = "", what[512], hex[65];
    const char* name;
    int repaired = 0;
    for (int i = 0; i < nfiles; ++i) {
        if (!parse_entry(files[i], hex, &name)) {
            say("python.cfg's file=%s is not '<sha256> <path>' (the FMU is damaged: build it again)", files[i]);
            return 0;
        }
        if (own_parents(out, name, 0)) {
            if (verified(out, name, hex, what, sizeof what)) continue;
        } else {
            snprintf(what, sizeof what, "%s", reason); /* a folder of it missing or not private */
        }
        size_t used = strlen(damage);
        snprintf(damage + used, sizeof damage - used, "%s%s", used ? ", " : "", what);
        if (!install(source, out, name, hex)) {
            char cause[sizeof reason];
            snprintf(cause, sizeof cause, "%s", reason);
            say("the cache %s is damaged (%s) and cannot be repaired: %s", out, damage, cause);
            return 0;
        }
        ++repaired;
    }
    if (repaired) {
        fsync_dir(out);
        snprintf(note, note_size, "the cache %s was damaged (%s): %d file%s copied again from %s", out, damage,
                 repaired, repaired == 1 ? "" : "s", source);
    }
    return 1;
}

/* ---- the private temporary folder -------------------------------------------------------- */
static char private_root[QFMU_PATH_MAX + 64];
static char (*private_files)[QFMU_CACHE_ENTRY];
static int private_count;
static pid_t private_owner; /* a forked child that exits leaves its parent's folder alone */

static void remove_private(void)
{
    if (private_root[0] && getpid() == private_owner) remove_tree(private_root, private_files, private_count);
}

/* The loader stays mapped to the end of the process (its exit handler removes the folder:
 * unloading it earlier would run that handler while Python still imports from there). */
static void keep_loader(void)
{
    Dl_info dli;
    if (dladdr((const void*)&keep_loader, &dli) && dli.dli_fname)
        dlopen(dli.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}

static int use_private(const char* source, char (*files)[QFMU_CACHE_ENTRY], int nfiles, char* out,
                       size_t size, char* tried, size_t tried_size)
{
    const char* tmpdir = getenv("TMPDIR");
    const char* places[] = {tmpdir && tmpdir[0] == '/' ? tmpdir : NULL, "/tmp", "/var/tmp", "/dev/shm"};
    tried[0] = '\0';
    for (size_t i = 0; i < sizeof places / sizeof places[0]; ++i) {
        if (!places[i] || (i && tmpdir && strcmp(places[i], tmpdir) == 0)) continue;
        char tmp[QFMU_PATH_MAX + 64];
        snprintf(tmp, sizeof tmp, "%s/quadfmu-python-XXXXXX", places[i]);
        int ok = qfmu_is_dir(places[i]) && trusted_path(places[i]) && !noexec(places[i]);
        if (ok && !mkdtemp(tmp)) {
            say("cannot create a folder in %s: %s", places[i], strerror(errno));
            ok = 0;
        }
        if (ok && !fill(source, tmp, files, nfiles)) {
            remove_tree(tmp, files, nfiles);
            ok = 0;
        }
        if (ok) {
            snprintf(out, size, "%s", tmp);
            snprintf(private_root, sizeof private_root, "%s", tmp);
            private_files = files;
            private_count = nfiles;
            private_owner = getpid();
            keep_loader();
            atexit(remove_private);
            return 1;
        }
        if (!qfmu_is_dir(places[i])) say("%s is not a folder", places[i]);
        size_t used = strlen(tried);
        snprintf(tried + used, tried_size - used, "%s%s", used ? "; " : "", reason);
    }
    return 0;
}

int qfmu_bundle_folder(const char* source, const char* version, const char* digest,
                       char (*files)[QFMU_CACHE_ENTRY], int nfiles, char* out, size_t size,
                       char* note, size_t note_size, char* why, size_t why_size)
{
    note[0] = '\0';
    reason[0] = '\0';
    if (use_cache(source, version, digest, files, nfiles, out, size, note, note_size)) return 1;
    char cache[sizeof reason], tried[2 * sizeof reason];
    snprintf(cache, sizeof cache, "%s", reason);
    if (use_private(source, files, nfiles, out, size, tried, sizeof tried)) {
        snprintf(note, note_size, "the per-user cache is not used (%s): the bundled interpreter runs from the "
                 "private folder %s, removed at exit", cache, out);
        return 1;
    }
    snprintf(why, why_size, "the per-user cache cannot be used (%s), nor a private temporary folder (%s)", cache,
             tried);
    return 0;
}

#else
typedef int qfmu_no_cache_here; /* Windows, macOS: no bundled interpreter there (see the top) */
#endif
