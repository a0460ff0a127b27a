// The simulated head's per-pixel geometry, traced once at Configure: which
// surface point each camera pixel sees, how the projector, the ambient light,
// the glow and (optionally) one bounce off other surfaces light it; and the
// ground truth along a ray.
#include <algorithm>
#include <cmath>

#include "hal/sim/sim_head.h"

namespace seamhead::sim {
namespace {

// Which face of a primitive a local hit point lies on (see Truth::face).
int FaceOf(const Primitive& prim, const Eigen::Vector3d& local) {
  if (prim.type == Primitive::Type::kBox) {
    int best = 0;
    double best_d = 1e300;
    for (int a = 0; a < 3; ++a)
      for (int sgn = 0; sgn < 2; ++sgn) {
        const double d = std::abs(local[a] - (sgn ? 0.5 : -0.5) * prim.size[a]);
        if (d < best_d) {
          best_d = d;
          best = 2 * a + sgn;
        }
      }
    return best;
  }
  if (prim.type == Primitive::Type::kCylinder) {
    const double half = 0.5 * prim.size.z();
    const double radial = std::hypot(local.x(), local.y());
    if (std::abs(radial - prim.size.x()) <= std::abs(std::abs(local.z()) - half)) return 0;
    return local.z() < 0 ? 1 : 2;
  }
  return 0;
}

// Two unit vectors completing the unit normal n to a right-handed frame
// (Duff et al., "Building an orthonormal basis, revisited", JCGT 2017).
void Basis(const Eigen::Vector3d& n, Eigen::Vector3d* t, Eigen::Vector3d* b) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double c = n.x() * n.y() * a;
  *t = Eigen::Vector3d(1.0 + sign * n.x() * n.x() * a, sign * c, -sign * n.x());
  *b = Eigen::Vector3d(c, sign + n.y() * n.y() * a, -n.y());
}

// The finalizer of MurmurHash3: well-mixed 32 bits.
std::uint32_t Mix(std::uint32_t h) {
  h ^= h >> 16;
  h *= 0x85EBCA6Bu;
  h ^= h >> 13;
  h *= 0xC2B2AE35u;
  h ^= h >> 16;
  return h;
}

}  // namespace

bool SimHead::Lit(const Eigen::Vector3d& p, const Eigen::Vector3d& n, ProjectorRay* ray) const {
  const Eigen::Vector3d q = proj_from_robot_ * p;
  if (q.z() <= 1e-6) return false;
  const ProjectorModel& pm = rig_.projector;
  const double u = pm.fx * q.x() / q.z() + pm.cx, v = pm.fy * q.y() / q.z() + pm.cy;
  if (u < 0 || v < 0 || u > pm.width - 1 || v > pm.height - 1) return false;
  const Eigen::Vector3d c = proj_centre_;
  const Eigen::Vector3d to_p = p - c;
  const double d = to_p.norm();
  const Eigen::Vector3d dir = to_p / d;
  const double ci = -n.dot(dir);
  if (ci <= 0) return false;
  if (scene_.Intersect(c, dir, 1e-6, d - 1e-3 - 1e-7 * d, nullptr)) return false;  // shadow
  ray->cos_i = ci;
  ray->dist = d;
  ray->z = q.z();
  ray->uv = {u, v};
  return true;
}

double SimHead::SteadyRadiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& dir,
                               double albedo, const Material& mat) const {
  const Environment& env = scene_.environment();
  const double k = albedo * env.ambient.value_or(rig_.radiometry.ambient);
  if (!env.glow) return k;
  const Eigen::Vector3d to_glow = env.glow_position_mm - p;
  const double d = to_glow.norm();
  const Eigen::Vector3d l = to_glow / d;
  const double ci = n.dot(l);
  if (ci <= 0 || scene_.Intersect(p, l, 1e-3, d - 1e-3, nullptr)) return k;  // facing away, or shadowed
  const double ref = rig_.radiometry.reference_mm;
  const double e = env.glow_power * ref * ref / (d * d);
  const double spec = std::pow(std::max(0.0, n.dot((l - dir).normalized())), mat.shininess);
  return k + e * (albedo * ci + mat.specular * spec);
}

void SimHead::AddBounceTaps(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& dir,
                            double albedo, const Material& mat, std::uint32_t jitter,
                            std::vector<Tap>* taps) const {
  const Interreflection& ir = scene_.interreflection();
  const double ref2 = rig_.radiometry.reference_mm * rig_.radiometry.reference_mm;
  const Defocus& defocus = rig_.projector.defocus;
  // Light leaving Q = the surface seen from p along w, toward p: its diffuse
  // radiance per unit projector radiance, times scale.
  const auto bounce = [&](const Eigen::Vector3d& w, double scale) {
    Hit q;
    if (!scene_.Intersect(p, w, 1e-3, 1e6, &q)) return;
    ProjectorRay pr;
    if (!Lit(p + q.t * w, q.normal, &pr)) return;
    const double albedo_q = scene_.object(q.object).material.AlbedoAt(q.local);
    const double weight = scale * albedo_q * pr.cos_i * ref2 / (pr.dist * pr.dist);
    if (!(weight > 0)) return;
    taps->push_back({static_cast<float>(pr.uv.x()), static_cast<float>(pr.uv.y()), static_cast<float>(weight),
                     static_cast<float>(defocus.Sigma(rig_.projector.blur_sigma_px, pr.z))});
  };
  Eigen::Vector3d t, b;
  Basis(n, &t, &b);
  if (albedo > 0 && ir.diffuse_samples > 0) {  // diffuse: cosine-weighted directions about n
    const double scale = albedo / ir.diffuse_samples;
    for (int k = 0; k < ir.diffuse_samples; ++k) {
      const Eigen::Vector2d& s = diffuse_samples_[k];
      const double r = std::sqrt(s.x()), phi = 2 * M_PI * s.y();
      bounce(r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(1 - s.x()) * n, scale);
    }
  }
  if (mat.specular > 0 && ir.glossy_samples > 0) {  // glossy: half vectors from the lobe (n.h)^shininess
    const double scale = mat.specular / ir.glossy_samples;
    const Eigen::Vector3d v = -dir;
    const Eigen::Vector2d shift((jitter >> 8) / 16777216.0, (Mix(jitter) >> 8) / 16777216.0);
    for (int k = 0; k < ir.glossy_samples; ++k) {
      Eigen::Vector2d s = glossy_samples_[k] + shift;
      s -= s.array().floor().matrix();
      const double cos_h = std::pow(s.x(), 1.0 / (mat.shininess + 1)), phi = 2 * M_PI * s.y();
      const double sin_h = std::sqrt(std::max(0.0, 1 - cos_h * cos_h));
      const Eigen::Vector3d h = sin_h * std::cos(phi) * t + sin_h * std::sin(phi) * b + cos_h * n;
      const Eigen::Vector3d w = 2 * v.dot(h) * h - v;
      if (w.dot(n) > 1e-6) bounce(w.normalized(), scale);
    }
  }
}

void SimHead::TraceCamera(int cam) {
  const CameraModel& m = cam == 0 ? rig_.left : rig_.right;
  const Eigen::Isometry3d& T = robot_from_cam_[cam];
  const Eigen::Vector3d origin = T.translation();
  const Radiometry& rad = rig_.radiometry;
  const ProjectorModel& pm = rig_.projector;
  CameraGeom& geom = geom_[cam];
  const bool bounce = scene_.interreflection().on();
  const std::uint32_t seed_bits = Mix(scene_.interreflection().seed * 2u + static_cast<std::uint32_t>(cam));
  geom.taps.clear();
  if (bounce) geom.tap_start[0] = 0;
  // Radiance coefficients of a surface point hit along dir with the given
  // albedo; false when the projector does not light it.
  const auto shade = [&](const Eigen::Vector3d& dir, const Hit& hit, double albedo, double* k_proj,
                         ProjectorRay* pr) {
    const Material& mat = scene_.object(hit.object).material;
    const Eigen::Vector3d p = origin + hit.t * dir;
    if (!Lit(p, hit.normal, pr)) return false;
    const double falloff = (rad.reference_mm * rad.reference_mm) / (pr->dist * pr->dist);
    const Eigen::Vector3d l = (proj_centre_ - p).normalized();
    const Eigen::Vector3d v = -dir;
    const Eigen::Vector3d hv = (l + v).normalized();
    const double spec = std::pow(std::max(0.0, hit.normal.dot(hv)), mat.shininess);
    *k_proj = falloff * (albedo * pr->cos_i + mat.specular * spec);
    return true;
  };
  for (int y = 0; y < m.height; ++y) {
    for (int x = 0; x < m.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * m.width + x;
      PixelGeom& g = geom.px[i];
      g = {-1.f, -1.f, 0.f, 0.f};
      geom.depth.view().at(x, y) = 0.f;
      const Eigen::Vector3d ray = geom.rays[i].cast<double>();
      const Eigen::Vector3d dir = (T.linear() * ray).normalized();
      Hit hit;
      const bool found = scene_.Intersect(origin, dir, 1e-6, 1e6, &hit);
      if (found) geom.depth.view().at(x, y) = static_cast<float>(hit.t / ray.norm());
      const Eigen::Vector3d rx = (x + 1 < m.width ? geom.rays[i + 1] : geom.rays[i]).cast<double>() - ray;
      const Eigen::Vector3d ry =
          (y + 1 < m.height ? geom.rays[i + m.width] : geom.rays[i]).cast<double>() - ray;
      double albedo = 0;  // of the central ray's surface point
      double proj_z = 0;  // its depth in the projector frame (lit pixels)
      if (scene_.has_gaps() &&
          scene_.NearGap(origin, dir, found ? hit.t : 1e6, 2.0 * std::max(rx.norm(), ry.norm()))) {
        // Near the edge of a gap (a seam a few px wide) the pixel integrates
        // 4x4 sub-pixel rays: some see the plate, some what lies behind. The
        // projector coordinate (and depth) is the lit rays' mean weighted by their share.
        double amb = 0, proj = 0, z_sum = 0;
        Eigen::Vector2d uv_sum = Eigen::Vector2d::Zero();
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const Eigen::Vector3d sub = ray + ((sx + 0.5) / 4 - 0.5) * rx + ((sy + 0.5) / 4 - 0.5) * ry;
            const Eigen::Vector3d sd = (T.linear() * sub).normalized();
            Hit sh;
            if (!scene_.Intersect(origin, sd, 1e-6, 1e6, &sh)) continue;
            const Material& mat = scene_.object(sh.object).material;
            const double a = mat.AlbedoAt(sh.local);
            amb += SteadyRadiance(origin + sh.t * sd, sh.normal, sd, a, mat);
            double k = 0;
            ProjectorRay pr;
            if (!shade(sd, sh, a, &k, &pr)) continue;
            proj += k;
            uv_sum += k * pr.uv;
            z_sum += k * pr.z;
          }
        g.k_amb = static_cast<float>(amb / 16);
        if (proj > 0) {
          g.u = static_cast<float>(uv_sum.x() / proj);
          g.v = static_cast<float>(uv_sum.y() / proj);
          g.k_proj = static_cast<float>(proj / 16);
          proj_z = z_sum / proj;
        }
        if (found) albedo = scene_.object(hit.object).material.AlbedoAt(hit.local);
      } else if (found) {
        const Material& mat = scene_.object(hit.object).material;
        albedo = mat.albedo;
        if (mat.checker_mm > 0) {
          // Printed texture: average the albedo over 4x4 sub-pixel rays, as the
          // pixel integrates light over its area.
          const Eigen::Isometry3d inv = scene_.object(hit.object).pose.inverse();
          double sum = 0;
          for (int sy = 0; sy < 4; ++sy)
            for (int sx = 0; sx < 4; ++sx) {
              const Eigen::Vector3d sub = ray + ((sx + 0.5) / 4 - 0.5) * rx + ((sy + 0.5) / 4 - 0.5) * ry;
              const Eigen::Vector3d o = inv * origin, d = inv.linear() * (T.linear() * sub);
              const double t = -o.z() / d.z();  // plane z = 0 in its own frame
              sum += mat.AlbedoAt(o + t * d);
            }
          albedo = sum / 16;
        }
        g.k_amb = static_cast<float>(SteadyRadiance(origin + hit.t * dir, hit.normal, dir, albedo, mat));
        double k = 0;
        ProjectorRay pr;
        if (shade(dir, hit, albedo, &k, &pr)) {
          g.u = static_cast<float>(pr.uv.x());
          g.v = static_cast<float>(pr.uv.y());
          g.k_proj = static_cast<float>(k);
          proj_z = pr.z;
        }
      }
      // Defocus: the sigmas for now (level coordinates once ChooseBlurLevels ran); -1: not looked up.
      if (pm.defocus.on())
        geom.proj_level.view().at(x, y) =
            g.u >= 0 ? static_cast<float>(pm.defocus.Sigma(pm.blur_sigma_px, proj_z)) : -1.f;
      if (rad.defocus.on())
        geom.cam_level.view().at(x, y) =
            found ? static_cast<float>(rad.defocus.Sigma(rad.blur_sigma_px, hit.t / ray.norm())) : -1.f;
      if (bounce) {
        if (found)
          AddBounceTaps(origin + hit.t * dir, hit.normal, dir, albedo, scene_.object(hit.object).material,
                        Mix(seed_bits ^ static_cast<std::uint32_t>(i)), &geom.taps);
        geom.tap_start[i + 1] = static_cast<std::uint32_t>(geom.taps.size());
      }
    }
  }
}

SimHead::Truth SimHead::TraceLeftRay(const Eigen::Vector3d& dir_left) const {
  Truth t;
  const Eigen::Isometry3d& T = robot_from_cam_[0];
  const Eigen::Vector3d origin = T.translation();
  const Eigen::Vector3d dir = (T.linear() * dir_left).normalized();
  Hit hit;
  if (!scene_.Intersect(origin, dir, 1e-6, 1e6, &hit)) return t;
  const Eigen::Vector3d p = origin + hit.t * dir;
  t.hit = true;
  t.point_left = T.inverse() * p;
  t.normal = hit.normal;
  t.object = hit.object;
  t.face = FaceOf(scene_.object(hit.object), hit.local);
  ProjectorRay pr;
  t.lit = Lit(p, hit.normal, &pr);
  // Right camera: inside its image (through its true lens), facing it, and nothing in between.
  const Eigen::Vector3d q = robot_from_cam_[1].inverse() * p;
  if (q.z() > 0) {
    const Eigen::Vector2d px = rig_.lens(1).Project(q);
    const Eigen::Vector3d c = robot_from_cam_[1].translation();
    const double dist = (p - c).norm();
    const Eigen::Vector3d rd = (p - c) / dist;
    t.seen_by_right = px.x() >= 0 && px.y() >= 0 && px.x() <= rig_.right.width - 1 &&
                      px.y() <= rig_.right.height - 1 && hit.normal.dot(rd) < 0 &&
                      !scene_.Intersect(c, rd, 1e-6, dist - 1e-3 - 1e-7 * dist, nullptr);
  }
  return t;
}

}  // namespace seamhead::sim
