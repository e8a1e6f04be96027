// vx_gpu_texture_rate: the card's measured fetch rates, the denominator of issue 5's "limit"
// (samples taken × fetches per sample against the card's measured trilinear rate).
//
// Every kernel marches rays like the ray caster: one thread per pixel of an orthographic view of an
// N³ volume, a warp covering neighbouring pixels (coherent), samples every `step` voxels from the
// ray's entry into the box to its exit. Patterns (each over several view directions and block
// shapes; one launch covers W × H rays, timed by CUDA events, median of --reps launches):
//
//   tex3d_trilinear   3D texture, int16, cudaReadModeNormalizedFloat, linear filter, clamp (the
//                     hardware sampler's volume fetch)
//   tex3d_point       the same array through a point-filtered texture object
//   global_nearest    one int16 load (__ldg) from the linear copy per sample
//   global_trilinear  eight int16 loads (__ldg) and the lerps per sample: the software sampler's
//                     fetch pattern (counted as one fetch = one trilinear sample)
//   tex2d_float4      2D texture of float4 (the pre-integration table, T × T, linear, clamp), at
//                     (s_prev, s_cur) of a smooth value field along the ray: near the diagonal and
//                     moving slowly, as pre-integrated lookups do
//   tex2d_half4       the same table stored as half floats (8 bytes an entry against 16): what a
//                     half-float copy of the TF tables would fetch at
//
//   vx_gpu_texture_rate [--json FILE] [--size N] [--image W] [--step S] [--reps R] [--table T]
//
// Exit status: 0 measured; 2 bad arguments; 3 no usable GPU (a clear message, nothing measured);
// 1 a CUDA error.

#include <cuda_fp16.h>
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

#define VX_BENCH_CHECK(expr)                                                                    \
    do {                                                                                        \
        const cudaError_t vxStatus_ = (expr);                                                   \
        if (vxStatus_ != cudaSuccess)                                                           \
            throw std::runtime_error(std::string("CUDA error ") + cudaGetErrorName(vxStatus_) + \
                                     " (" + cudaGetErrorString(vxStatus_) + ") in " #expr);     \
    } while (0)

// ---- rays ---------------------------------------------------------------------------------------

/// An orthographic view of the box [0, n−1]³ (voxel centres at integers): pixel (x, y) starts at
/// origin + (x + ½)·du + (y + ½)·dv and runs along dir (unit).
struct View {
    float3 origin, du, dv, dir;
};

__device__ inline float3 operator+(float3 a, float3 b) {
    return make_float3(a.x + b.x, a.y + b.y, a.z + b.z);
}
__device__ inline float3 operator*(float3 a, float s) {
    return make_float3(a.x * s, a.y * s, a.z * s);
}

/// [t0, t1] of the ray inside [0, hi]³; t0 > t1 when it misses.
__device__ inline void clipBox(float3 o, float3 d, float hi, float& t0, float& t1) {
    t0 = 0.0f;
    t1 = 1e30f;
    const float oc[3] = {o.x, o.y, o.z}, dc[3] = {d.x, d.y, d.z};
    for (int a = 0; a < 3; ++a) {
        if (fabsf(dc[a]) < 1e-12f) {
            if (oc[a] < 0.0f || oc[a] > hi) t0 = 2e30f;
            continue;
        }
        const float inv = 1.0f / dc[a];
        float ta = (0.0f - oc[a]) * inv, tb = (hi - oc[a]) * inv;
        if (ta > tb) {
            const float t = ta;
            ta = tb;
            tb = t;
        }
        t0 = fmaxf(t0, ta);
        t1 = fminf(t1, tb);
    }
}

// ---- fetchers: one sample at a position in voxel index units
// -------------------------------------

struct Tex3D {  // linear or point, per the texture object
    cudaTextureObject_t tex;
    __device__ float operator()(float3 p) const {
        return tex3D<float>(tex, p.x + 0.5f, p.y + 0.5f, p.z + 0.5f);
    }
};

struct GlobalNearest {
    const short* v;
    int n;
    __device__ float operator()(float3 p) const {
        const int x = min(max(__float2int_rn(p.x), 0), n - 1);
        const int y = min(max(__float2int_rn(p.y), 0), n - 1);
        const int z = min(max(__float2int_rn(p.z), 0), n - 1);
        return float(__ldg(v + (std::size_t(z) * n + y) * n + x));
    }
};

struct GlobalTrilinear {  // as samplers.h's TrilinearSampler<int16_t, float>
    const short* v;
    int n;
    __device__ float operator()(float3 p) const {
        const float hi = float(n - 1);
        const float cx = fminf(fmaxf(p.x, 0.0f), hi), cy = fminf(fmaxf(p.y, 0.0f), hi),
                    cz = fminf(fmaxf(p.z, 0.0f), hi);
        const int ix = min(int(cx), n - 2), iy = min(int(cy), n - 2), iz = min(int(cz), n - 2);
        const float fx = cx - float(ix), fy = cy - float(iy), fz = cz - float(iz);
        const std::size_t sy = std::size_t(n), sz = std::size_t(n) * std::size_t(n);
        const short* b = v + std::size_t(iz) * sz + std::size_t(iy) * sy + std::size_t(ix);
        const float c000 = __ldg(b), c100 = __ldg(b + 1), c010 = __ldg(b + sy),
                    c110 = __ldg(b + sy + 1);
        const float c001 = __ldg(b + sz), c101 = __ldg(b + sz + 1), c011 = __ldg(b + sz + sy),
                    c111 = __ldg(b + sz + sy + 1);
        const float c00 = c000 + (c100 - c000) * fx, c10 = c010 + (c110 - c010) * fx;
        const float c01 = c001 + (c101 - c001) * fx, c11 = c011 + (c111 - c011) * fx;
        const float c0 = c00 + (c10 - c00) * fy, c1 = c01 + (c11 - c01) * fy;
        return c0 + (c1 - c0) * fz;
    }
};

/// Pre-integration table lookups: s(p) a smooth value field in table texels, fetched at
/// (s(previous sample), s(this sample)).
struct Tex2DPair {
    cudaTextureObject_t tex;
    float3 g;         ///< texels per voxel along x, y, z
    float stepShift;  ///< s(p) − s(p − step·dir)
    __device__ float operator()(float3 p) const {
        const float s = p.x * g.x + p.y * g.y + p.z * g.z;
        const float4 e = tex2D<float4>(tex, s - stepShift + 0.5f, s + 0.5f);
        return e.x + e.w;
    }
};

/// One thread per pixel; every thread of a warp reaches the warp-level sum (no early return), so
/// block sizes must be multiples of 32.
template <class Fetch>
__global__ void marchKernel(Fetch fetch, View view, int width, int height, float hi, float step,
                            float* out, unsigned long long* fetches) {
    const int x = int(blockIdx.x * blockDim.x + threadIdx.x);
    const int y = int(blockIdx.y * blockDim.y + threadIdx.y);
    unsigned long long n = 0;
    if (x < width && y < height) {
        const float3 o = view.origin + view.du * (float(x) + 0.5f) + view.dv * (float(y) + 0.5f);
        float t0, t1;
        clipBox(o, view.dir, hi, t0, t1);
        float acc = 0.0f;
        if (t0 <= t1) {
            const int count = int(floorf((t1 - t0) / step)) + 1;
            for (int j = 0; j < count; ++j) acc += fetch(o + view.dir * (t0 + float(j) * step));
            n = unsigned(count);
        }
        out[std::size_t(y) * std::size_t(width) + std::size_t(x)] = acc;  // keeps every fetch live
    }
    for (int s = 16; s > 0; s >>= 1) n += __shfl_down_sync(0xffffffffu, n, s);
    if ((threadIdx.y * blockDim.x + threadIdx.x) % 32u == 0u && n) atomicAdd(fetches, n);
}

__global__ void fillVolume(short* v, int n) {
    const std::size_t total = std::size_t(n) * n * n;
    for (std::size_t i = blockIdx.x * std::size_t(blockDim.x) + threadIdx.x; i < total;
         i += std::size_t(gridDim.x) * blockDim.x) {
        const int x = int(i % std::size_t(n)), y = int((i / std::size_t(n)) % std::size_t(n)),
                  z = int(i / (std::size_t(n) * n));
        // CT-like: a smooth body of −1000 … 1500 HU with fine texture (values do not change a
        // texture unit's rate, but a constant volume could flatter the caches of nothing).
        const float body =
            1000.0f * __sinf(0.031f * float(x)) * __cosf(0.027f * float(y) - 0.019f * float(z));
        const int tex =
            int((unsigned(x) * 73856093u ^ unsigned(y) * 19349663u ^ unsigned(z) * 83492791u) %
                61u) -
            30;
        v[i] = short(max(-1000, min(3000, int(body) + 300 + tex)));
    }
}

__global__ void fillTable(float4* t, int n) {
    const int i = int(blockIdx.x * blockDim.x + threadIdx.x);
    if (i >= n * n) return;
    const float a = float(i % n) / float(n), b = float(i / n) / float(n);
    t[i] = make_float4(a, b, 0.5f * (a + b), 0.25f * a * b);
}

/// The float4 table as half floats, for the tex2d_half4 pattern.
__global__ void tableToHalf(const float4* t, ushort4* h, int n) {
    const int i = int(blockIdx.x * blockDim.x + threadIdx.x);
    if (i >= n * n) return;
    const float4 e = t[i];
    h[i] = make_ushort4(__half_as_ushort(__float2half_rn(e.x)), __half_as_ushort(__float2half_rn(e.y)),
                        __half_as_ushort(__float2half_rn(e.z)), __half_as_ushort(__float2half_rn(e.w)));
}

// ---- host ---------------------------------------------------------------------------------------

struct ViewSpec {
    const char* name;
    double dir[3];
};

struct Result {
    std::string pattern, view;
    int bx, by;
    unsigned long long fetches;
    double medianMs, minMs, p90Ms;
    double pixelSpacing;
};

void normalize3(double v[3]) {
    const double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int k = 0; k < 3; ++k) v[k] /= l;
}

/// The view of the n³ box along `dir` covering its projection with width × height pixels.
View makeView(const double dirIn[3], int n, int width, int height, double& spacing) {
    double d[3] = {dirIn[0], dirIn[1], dirIn[2]};
    normalize3(d);
    // e1 ⟂ d (cross with the least aligned axis), e2 = d × e1.
    const int k = std::fabs(d[0]) <= std::fabs(d[1]) && std::fabs(d[0]) <= std::fabs(d[2]) ? 0
                  : std::fabs(d[1]) <= std::fabs(d[2])                                     ? 1
                                                                                           : 2;
    double a[3] = {0, 0, 0};
    a[k] = 1;
    double e1[3] = {a[1] * d[2] - a[2] * d[1], a[2] * d[0] - a[0] * d[2],
                    a[0] * d[1] - a[1] * d[0]};
    normalize3(e1);
    double e2[3] = {d[1] * e1[2] - d[2] * e1[1], d[2] * e1[0] - d[0] * e1[2],
                    d[0] * e1[1] - d[1] * e1[0]};
    const double h = 0.5 * (n - 1);
    double h1 = 0, h2 = 0, hd = 0;  // half extents of the box's projection
    for (int c = 0; c < 3; ++c) {
        h1 += std::fabs(e1[c]) * h;
        h2 += std::fabs(e2[c]) * h;
        hd += std::fabs(d[c]) * h;
    }
    spacing = std::max(2 * h1 / width, 2 * h2 / height);
    const double s1 = 2 * h1 / width, s2 = 2 * h2 / height;
    View v{};
    v.du = make_float3(float(e1[0] * s1), float(e1[1] * s1), float(e1[2] * s1));
    v.dv = make_float3(float(e2[0] * s2), float(e2[1] * s2), float(e2[2] * s2));
    v.dir = make_float3(float(d[0]), float(d[1]), float(d[2]));
    const double back = hd + 2;
    v.origin = make_float3(float(h - e1[0] * h1 - e2[0] * h2 - d[0] * back),
                           float(h - e1[1] * h1 - e2[1] * h2 - d[1] * back),
                           float(h - e1[2] * h1 - e2[2] * h2 - d[2] * back));
    return v;
}

template <class Fetch>
Result measure(const char* pattern, const ViewSpec& vs, Fetch fetch, int n, int width, int height,
               float step, int bx, int by, int reps, float* out, unsigned long long* counter,
               cudaEvent_t e0, cudaEvent_t e1) {
    Result r;
    r.pattern = pattern;
    r.view = vs.name;
    r.bx = bx;
    r.by = by;
    const View view = makeView(vs.dir, n, width, height, r.pixelSpacing);
    const dim3 block{unsigned(bx), unsigned(by), 1u};
    const dim3 grid{unsigned((width + bx - 1) / bx), unsigned((height + by - 1) / by), 1u};
    const float hi = float(n - 1);
    // Count once (the count does not depend on the block shape), then warm up.
    VX_BENCH_CHECK(cudaMemset(counter, 0, sizeof(unsigned long long)));
    marchKernel<<<grid, block>>>(fetch, view, width, height, hi, step, out, counter);
    VX_BENCH_CHECK(cudaGetLastError());
    VX_BENCH_CHECK(cudaMemcpy(&r.fetches, counter, sizeof r.fetches, cudaMemcpyDeviceToHost));
    marchKernel<<<grid, block>>>(fetch, view, width, height, hi, step, out, counter);
    VX_BENCH_CHECK(cudaGetLastError());
    std::vector<double> ms;
    for (int i = 0; i < reps; ++i) {
        VX_BENCH_CHECK(cudaEventRecord(e0));
        marchKernel<<<grid, block>>>(fetch, view, width, height, hi, step, out, counter);
        VX_BENCH_CHECK(cudaGetLastError());
        VX_BENCH_CHECK(cudaEventRecord(e1));
        VX_BENCH_CHECK(cudaEventSynchronize(e1));
        float t = 0;
        VX_BENCH_CHECK(cudaEventElapsedTime(&t, e0, e1));
        ms.push_back(double(t));
    }
    std::sort(ms.begin(), ms.end());
    r.medianMs = ms[ms.size() / 2];
    r.minMs = ms.front();
    r.p90Ms = ms[std::min(ms.size() - 1, std::size_t(std::ceil(0.9 * double(ms.size()))) - 1)];
    return r;
}

std::string jsonString(const std::string& s) {
    std::string o = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') o += '\\';
        if (static_cast<unsigned char>(c) >= 0x20) o += c;
    }
    return o + "\"";
}

int run(int argc, char** argv) {
    std::string jsonPath;
    int n = 512, width = 1024, height = 1024, reps = 15, table = 512;
    float step = 0.5f;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (i + 1 >= argc) {
            std::fprintf(stderr, "%s: %s needs a value\n", argv[0], a.c_str());
            return 2;
        }
        const char* v = argv[++i];
        if (a == "--json")
            jsonPath = v;
        else if (a == "--size")
            n = std::atoi(v);
        else if (a == "--image")
            width = height = std::atoi(v);
        else if (a == "--step")
            step = float(std::atof(v));
        else if (a == "--reps")
            reps = std::atoi(v);
        else if (a == "--table")
            table = std::atoi(v);
        else {
            std::fprintf(stderr,
                         "usage: %s [--json FILE] [--size N] [--image W] [--step S] [--reps R] "
                         "[--table T]\n",
                         argv[0]);
            return 2;
        }
    }
    if (n < 2 || n > 2048 || width < 1 || width > 8192 || reps < 1 || !(step > 0) || table < 2 ||
        table > 8192) {
        std::fprintf(stderr, "%s: argument out of range\n", argv[0]);
        return 2;
    }

    int devices = 0;
    const cudaError_t st = cudaGetDeviceCount(&devices);
    if (st != cudaSuccess || devices == 0) {
        std::fprintf(stderr, "vx_gpu_texture_rate: no GPU to measure (%s); nothing measured.\n",
                     st != cudaSuccess ? cudaGetErrorString(st) : "no CUDA device");
        return 3;
    }
    VX_BENCH_CHECK(cudaSetDevice(0));
    cudaDeviceProp prop{};
    VX_BENCH_CHECK(cudaGetDeviceProperties(&prop, 0));
    int clockKHz = 0, memClockKHz = 0, runtime = 0, driver = 0;
    cudaDeviceGetAttribute(&clockKHz, cudaDevAttrClockRate, 0);
    cudaDeviceGetAttribute(&memClockKHz, cudaDevAttrMemoryClockRate, 0);
    cudaRuntimeGetVersion(&runtime);
    cudaDriverGetVersion(&driver);
    cudaGetLastError();
    std::printf(
        "vx_gpu_texture_rate on %s (sm_%d%d, %d SMs, %.0f MHz): %d³ int16 volume, %d×%d rays, step "
        "%.3g, "
        "median of %d\n",
        prop.name, prop.major, prop.minor, prop.multiProcessorCount, clockKHz / 1e3, n, width,
        height, double(step), reps);

    // The volume: linear copy (global patterns) and a 3D array (texture patterns).
    const std::size_t voxels = std::size_t(n) * n * n;
    short* linear = nullptr;
    VX_BENCH_CHECK(cudaMalloc(&linear, voxels * sizeof(short)));
    fillVolume<<<4 * prop.multiProcessorCount, 256>>>(linear, n);
    VX_BENCH_CHECK(cudaGetLastError());
    cudaArray_t array = nullptr;
    const cudaChannelFormatDesc ch = cudaCreateChannelDesc<short>();
    const cudaExtent extent = make_cudaExtent(std::size_t(n), std::size_t(n), std::size_t(n));
    VX_BENCH_CHECK(cudaMalloc3DArray(&array, &ch, extent));
    cudaMemcpy3DParms copy{};
    copy.srcPtr =
        make_cudaPitchedPtr(linear, std::size_t(n) * sizeof(short), std::size_t(n), std::size_t(n));
    copy.dstArray = array;
    copy.extent = extent;
    copy.kind = cudaMemcpyDeviceToDevice;
    VX_BENCH_CHECK(cudaMemcpy3D(&copy));
    auto makeTex3D = [&](cudaTextureFilterMode filter) {
        cudaResourceDesc res{};
        res.resType = cudaResourceTypeArray;
        res.res.array.array = array;
        cudaTextureDesc td{};
        td.addressMode[0] = td.addressMode[1] = td.addressMode[2] = cudaAddressModeClamp;
        td.filterMode = filter;
        td.readMode = cudaReadModeNormalizedFloat;
        td.normalizedCoords = 0;
        cudaTextureObject_t t = 0;
        VX_BENCH_CHECK(cudaCreateTextureObject(&t, &res, &td, nullptr));
        return t;
    };
    const cudaTextureObject_t texLinear = makeTex3D(cudaFilterModeLinear);
    const cudaTextureObject_t texPoint = makeTex3D(cudaFilterModePoint);

    // The pre-integration table: table² float4, linear, clamp.
    float4* tableLinear = nullptr;
    VX_BENCH_CHECK(cudaMalloc(&tableLinear, std::size_t(table) * table * sizeof(float4)));
    fillTable<<<(table * table + 255) / 256, 256>>>(tableLinear, table);
    VX_BENCH_CHECK(cudaGetLastError());
    cudaArray_t tableArray = nullptr;
    const cudaChannelFormatDesc ch4 = cudaCreateChannelDesc<float4>();
    VX_BENCH_CHECK(cudaMallocArray(&tableArray, &ch4, std::size_t(table), std::size_t(table)));
    VX_BENCH_CHECK(cudaMemcpy2DToArray(
        tableArray, 0, 0, tableLinear, std::size_t(table) * sizeof(float4),
        std::size_t(table) * sizeof(float4), std::size_t(table), cudaMemcpyDeviceToDevice));
    auto tableTexture = [](cudaArray_t a) {
        cudaResourceDesc res{};
        res.resType = cudaResourceTypeArray;
        res.res.array.array = a;
        cudaTextureDesc td{};
        td.addressMode[0] = td.addressMode[1] = cudaAddressModeClamp;
        td.filterMode = cudaFilterModeLinear;
        td.readMode = cudaReadModeElementType;
        td.normalizedCoords = 0;
        cudaTextureObject_t t = 0;
        VX_BENCH_CHECK(cudaCreateTextureObject(&t, &res, &td, nullptr));
        return t;
    };
    const cudaTextureObject_t tex2 = tableTexture(tableArray);
    // The same table as half floats.
    ushort4* tableHalfLinear = nullptr;
    VX_BENCH_CHECK(cudaMalloc(&tableHalfLinear, std::size_t(table) * table * sizeof(ushort4)));
    tableToHalf<<<(table * table + 255) / 256, 256>>>(tableLinear, tableHalfLinear, table);
    VX_BENCH_CHECK(cudaGetLastError());
    cudaArray_t tableHalfArray = nullptr;
    const cudaChannelFormatDesc chHalf4 = cudaCreateChannelDescHalf4();
    VX_BENCH_CHECK(cudaMallocArray(&tableHalfArray, &chHalf4, std::size_t(table), std::size_t(table)));
    VX_BENCH_CHECK(cudaMemcpy2DToArray(
        tableHalfArray, 0, 0, tableHalfLinear, std::size_t(table) * sizeof(ushort4),
        std::size_t(table) * sizeof(ushort4), std::size_t(table), cudaMemcpyDeviceToDevice));
    const cudaTextureObject_t tex2Half = tableTexture(tableHalfArray);

    float* out = nullptr;
    unsigned long long* counter = nullptr;
    VX_BENCH_CHECK(cudaMalloc(&out, std::size_t(width) * height * sizeof(float)));
    VX_BENCH_CHECK(cudaMalloc(&counter, sizeof(unsigned long long)));
    cudaEvent_t e0, e1;
    VX_BENCH_CHECK(cudaEventCreate(&e0));
    VX_BENCH_CHECK(cudaEventCreate(&e1));
    VX_BENCH_CHECK(cudaDeviceSynchronize());

    const ViewSpec views[] = {{"axis_z", {0, 0, 1}},
                              {"axis_x", {1, 0, 0}},
                              {"oblique_111", {1, 1, 1}},
                              {"oblique_30_20", {0.3, 0.5, 0.81}}};
    const int blocks[][2] = {{8, 8}, {16, 8}, {32, 4}, {16, 16}, {32, 8}};
    std::vector<Result> results;
    for (const ViewSpec& vs : views) {
        // The 2D table's value field: s spans ~0.9 of the table across the box, so neighbouring
        // samples differ by ≲ 1 texel (step 0.5), as a smooth CT region does.
        double d[3] = {vs.dir[0], vs.dir[1], vs.dir[2]};
        normalize3(d);
        const double gs = 0.9 * table / (n - 1) / (0.37 + 0.29 + 0.19);
        const float3 g = make_float3(float(0.37 * gs), float(0.29 * gs), float(0.19 * gs));
        const float shift = float(step * (d[0] * g.x + d[1] * g.y + d[2] * g.z));
        for (const auto& b : blocks) {
            results.push_back(measure("tex3d_trilinear", vs, Tex3D{texLinear}, n, width, height,
                                      step, b[0], b[1], reps, out, counter, e0, e1));
            results.push_back(measure("tex3d_point", vs, Tex3D{texPoint}, n, width, height, step,
                                      b[0], b[1], reps, out, counter, e0, e1));
            results.push_back(measure("global_nearest", vs, GlobalNearest{linear, n}, n, width,
                                      height, step, b[0], b[1], reps, out, counter, e0, e1));
            results.push_back(measure("global_trilinear", vs, GlobalTrilinear{linear, n}, n, width,
                                      height, step, b[0], b[1], reps, out, counter, e0, e1));
            results.push_back(measure("tex2d_float4", vs, Tex2DPair{tex2, g, shift}, n, width,
                                      height, step, b[0], b[1], reps, out, counter, e0, e1));
            results.push_back(measure("tex2d_half4", vs, Tex2DPair{tex2Half, g, shift}, n, width,
                                      height, step, b[0], b[1], reps, out, counter, e0, e1));
        }
    }

    std::printf("%-17s %-14s %-6s %8s %12s %10s %14s\n", "pattern", "view", "block", "spacing",
                "fetches", "median ms", "fetches/s");
    for (const Result& r : results) {
        std::printf("%-17s %-14s %2dx%-3d %8.3f %12llu %10.3f %14.4g\n", r.pattern.c_str(),
                    r.view.c_str(), r.bx, r.by, r.pixelSpacing, r.fetches, r.medianMs,
                    double(r.fetches) / (r.medianMs * 1e-3));
    }
    // Best per pattern (over views and block shapes) and per (pattern, view).
    const char* patterns[] = {"tex3d_trilinear", "tex3d_point", "global_nearest",
                              "global_trilinear", "tex2d_float4", "tex2d_half4"};
    auto rate = [](const Result& r) { return double(r.fetches) / (r.medianMs * 1e-3); };
    std::printf("\nbest over block shapes (fetches/s):\n");
    for (const char* p : patterns) {
        std::printf("  %-17s", p);
        for (const ViewSpec& vs : views) {
            double best = 0;
            for (const Result& r : results)
                if (r.pattern == p && r.view == vs.name) best = std::max(best, rate(r));
            std::printf(" %s %.4g", vs.name, best);
        }
        std::printf("\n");
    }

    if (!jsonPath.empty()) {
        FILE* f = std::fopen(jsonPath.c_str(), "w");
        if (!f) {
            std::fprintf(stderr, "%s: cannot write %s\n", argv[0], jsonPath.c_str());
            return 1;
        }
        std::fprintf(f, "{\n  \"program\": \"vx_gpu_texture_rate\",\n  \"device\": %s,\n",
                     jsonString(prop.name).c_str());
        std::fprintf(
            f,
            "  \"compute_capability\": \"%d.%d\",\n  \"multiprocessors\": %d,\n  \"clock_khz\": "
            "%d,\n"
            "  \"memory_clock_khz\": %d,\n  \"cuda_runtime\": %d,\n  \"cuda_driver\": %d,\n",
            prop.major, prop.minor, prop.multiProcessorCount, clockKHz, memClockKHz, runtime,
            driver);
        std::fprintf(f,
                     "  \"volume\": {\"dims\": [%d, %d, %d], \"type\": \"int16\", \"read_mode\": "
                     "\"normalized_float\", \"filter\": \"linear (tex3d_point: point)\", "
                     "\"address\": \"clamp\"},\n",
                     n, n, n);
        std::fprintf(f,
                     "  \"table\": {\"dims\": [%d, %d], \"type\": \"float4 (tex2d_half4: half4)\", \"filter\": "
                     "\"linear\", \"address\": "
                     "\"clamp\"},\n",
                     table, table);
        std::fprintf(f, "  \"image\": [%d, %d],\n  \"step_voxels\": %.6g,\n  \"reps\": %d,\n",
                     width, height, double(step), reps);
        std::fprintf(f,
                     "  \"timing\": \"CUDA events around one launch of width x height rays; median "
                     "of reps\",\n");
        std::fprintf(f, "  \"best_fetches_per_s\": {");
        for (std::size_t k = 0; k < sizeof patterns / sizeof patterns[0]; ++k) {
            const Result* best = nullptr;
            for (const Result& r : results)
                if (r.pattern == patterns[k] && (!best || rate(r) > rate(*best))) best = &r;
            std::fprintf(
                f,
                "%s\n    \"%s\": {\"fetches_per_s\": %.6g, \"view\": \"%s\", \"block\": [%d, %d]}",
                k ? "," : "", patterns[k], best ? rate(*best) : 0.0, best ? best->view.c_str() : "",
                best ? best->bx : 0, best ? best->by : 0);
        }
        std::fprintf(f, "\n  },\n  \"results\": [");
        for (std::size_t k = 0; k < results.size(); ++k) {
            const Result& r = results[k];
            std::fprintf(
                f,
                "%s\n    {\"pattern\": \"%s\", \"view\": \"%s\", \"block\": [%d, %d], "
                "\"pixel_spacing_voxels\": "
                "%.4f, \"fetches\": %llu, \"median_ms\": %.5f, \"min_ms\": %.5f, \"p90_ms\": %.5f, "
                "\"fetches_per_s\": %.6g}",
                k ? "," : "", r.pattern.c_str(), r.view.c_str(), r.bx, r.by, r.pixelSpacing,
                r.fetches, r.medianMs, r.minMs, r.p90Ms, rate(r));
        }
        std::fprintf(f, "\n  ]\n}\n");
        std::fclose(f);
        std::printf("wrote %s\n", jsonPath.c_str());
    }

    cudaEventDestroy(e0);
    cudaEventDestroy(e1);
    cudaDestroyTextureObject(texLinear);
    cudaDestroyTextureObject(texPoint);
    cudaDestroyTextureObject(tex2);
    cudaDestroyTextureObject(tex2Half);
    cudaFreeArray(array);
    cudaFreeArray(tableArray);
    cudaFreeArray(tableHalfArray);
    cudaFree(tableHalfLinear);
    cudaFree(linear);
    cudaFree(tableLinear);
    cudaFree(out);
    cudaFree(counter);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_gpu_texture_rate: %s\n", e.what());
        return 1;
    }
}
