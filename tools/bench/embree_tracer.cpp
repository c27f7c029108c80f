#include "embree_tracer.hpp"

#include <embree3/rtcore.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace quadvis::bench {

struct EmbreeTracer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  const Mesh* mesh = nullptr;
  std::atomic<std::ptrdiff_t> bytes{0};
  std::ptrdiff_t scene_bytes = 0;
  double build_ms = 0;
};

namespace {

/// The intersect context with what the skip filter needs; Embree hands the context back to
/// the filter, so the filter can cast it to this.
struct SkipContext {
  RTCIntersectContext ctx;
  const Mesh* mesh;
  const Ray* ray;
};

void skip_filter(const RTCFilterFunctionNArguments* args) {
  const auto* sc = reinterpret_cast<const SkipContext*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    if (skips(*sc->mesh, *sc->ray, prim)) args->valid[i] = 0;
  }
}

bool monitor(void* user, std::ptrdiff_t bytes, bool) {
  static_cast<std::atomic<std::ptrdiff_t>*>(user)->fetch_add(bytes);
  return true;
}

void init_context(SkipContext& sc, const Mesh& mesh, const Ray& r) {
  rtcInitIntersectContext(&sc.ctx);
  sc.mesh = &mesh;
  sc.ray = &r;
  if (r.skip_vertex != kInvalid || r.skip_triangle != kInvalid) sc.ctx.filter = &skip_filter;
}

RTCRay to_rtc(const Ray& r) {
  RTCRay e{};
  e.org_x = r.origin.x;
  e.org_y = r.origin.y;
  e.org_z = r.origin.z;
  e.dir_x = r.dir.x;
  e.dir_y = r.dir.y;
  e.dir_z = r.dir.z;
  e.tnear = r.tnear;
  e.tfar = r.tfar;
  e.mask = 0xFFFFFFFFu;
  e.flags = 0;
  return e;
}

}  // namespace

EmbreeTracer::EmbreeTracer(const Mesh& mesh, EmbreeQuality quality) : impl_(std::make_unique<Impl>()) {
  impl_->mesh = &mesh;
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw std::runtime_error("embree: rtcNewDevice failed");
  rtcSetDeviceMemoryMonitorFunction(impl_->device, &monitor, &impl_->bytes);
  const auto start = std::chrono::steady_clock::now();
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION));
  rtcSetSceneBuildQuality(impl_->scene, quality == EmbreeQuality::high ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  // Shared buffers would tie Embree's padding rules to our arrays; copy into its own.
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), mesh.positions.size()));
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    v[3 * i] = mesh.positions[i].x;
    v[3 * i + 1] = mesh.positions[i].y;
    v[3 * i + 2] = mesh.positions[i].z;
  }
  auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                           3 * sizeof(unsigned), mesh.triangles.size()));
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) t[3 * i + k] = mesh.triangles[i][k];
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  const std::ptrdiff_t before_build = impl_->bytes.load();
  rtcCommitScene(impl_->scene);
  impl_->build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  // The acceleration structure: what the build allocated beyond the geometry buffers.
  impl_->scene_bytes = impl_->bytes.load() - before_build;
}

EmbreeTracer::~EmbreeTracer() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

std::size_t EmbreeTracer::memory_bytes() const { return std::size_t(std::max<std::ptrdiff_t>(0, impl_->scene_bytes)); }
double EmbreeTracer::build_ms() const { return impl_->build_ms; }

void EmbreeTracer::occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const {
  SkipContext sc;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    init_context(sc, *impl_->mesh, rays[i]);
    RTCRay r = to_rtc(rays[i]);
    rtcOccluded1(impl_->scene, &sc.ctx, &r);
    out[i] = r.tfar == -std::numeric_limits<float>::infinity() ? 1 : 0;
  }
}

void EmbreeTracer::intersect(std::span<const Ray> rays, std::span<Hit> out) const {
  SkipContext sc;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    init_context(sc, *impl_->mesh, rays[i]);
    RTCRayHit rh{};
    rh.ray = to_rtc(rays[i]);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(impl_->scene, &sc.ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
      out[i] = Hit{};
    } else {
      out[i] = {rh.ray.tfar, rh.hit.primID, rh.hit.u, rh.hit.v};
    }
  }
}

void EmbreeTracer::occluded_packets(std::span<const Ray> rays, std::span<std::uint8_t> out, int width) const {
  if (width != 8 && width != 16) throw std::invalid_argument("packet width must be 8 or 16");
  SkipContext sc;
  alignas(64) int valid[16];
  alignas(64) RTCRay16 p16;
  alignas(32) RTCRay8 p8;
  for (std::size_t base = 0; base < rays.size();) {
    // A packet shares one context, so it holds rays with the same skip rule only.
    std::size_t n = 1;
    while (n < std::size_t(width) && base + n < rays.size() &&
           rays[base + n].skip_vertex == rays[base].skip_vertex &&
           rays[base + n].skip_triangle == rays[base].skip_triangle)
      ++n;
    init_context(sc, *impl_->mesh, rays[base]);
    for (int k = 0; k < width; ++k) {
      valid[k] = std::size_t(k) < n ? -1 : 0;
      const Ray& r = rays[base + (std::size_t(k) < n ? std::size_t(k) : 0)];
      auto fill = [&](auto& p) {
        p.org_x[k] = r.origin.x;
        p.org_y[k] = r.origin.y;
        p.org_z[k] = r.origin.z;
        p.dir_x[k] = r.dir.x;
        p.dir_y[k] = r.dir.y;
        p.dir_z[k] = r.dir.z;
        p.tnear[k] = r.tnear;
        p.tfar[k] = r.tfar;
        p.mask[k] = 0xFFFFFFFFu;
        p.time[k] = 0.0f;
        p.flags[k] = 0;
        p.id[k] = unsigned(k);
      };
      if (width == 16) fill(p16); else fill(p8);
    }
    if (width == 16) rtcOccluded16(valid, impl_->scene, &sc.ctx, &p16);
    else rtcOccluded8(valid, impl_->scene, &sc.ctx, &p8);
    for (std::size_t k = 0; k < n; ++k)
      out[base + k] = (width == 16 ? p16.tfar[k] : p8.tfar[k]) == -std::numeric_limits<float>::infinity() ? 1 : 0;
    base += n;
  }
}

}  // namespace quadvis::bench
