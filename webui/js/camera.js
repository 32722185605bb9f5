// Orbit camera arithmetic and presets, in SceneState's world frame (server/scene.py): metres,
// +Y up, the car's front toward +Z; a direction (azimuth, elevation) in degrees is
// (cos el sin az, sin el, cos el cos az), azimuth 0 looks from the front, 90 from +X.

import { DEFAULT_CAMERA } from './state.js';

/** Orbit rate: 0.3 deg per CSS pixel turns the car half way round in a 600 px drag. */
export const ORBIT_DEG_PER_PX = 0.3;
/** Keyboard steps: 5 deg per arrow press, 10 % closer or further per +/-. */
export const KEY_ORBIT_DEG = 5;
export const KEY_ZOOM_FACTOR = 1.1;
/** Wheel: exp(deltaY * 0.0015) makes one notch (deltaY 100) about 16 % of the distance. */
export const WHEEL_ZOOM_PER_UNIT = 0.0015;
/** Elevation stays above -10 deg (a little under the car is useful, the floor is not) and
 *  below 89 deg (the orbit's pole, where azimuth stops meaning anything). */
export const ELEVATION_RANGE_DEG = [-10, 89];
/** Distance from the target: 5 cm is a loupe on the paint (flake scale), 40 m a car down a street. */
export const DISTANCE_RANGE_M = [0.05, 40];

const rad = (d) => (d * Math.PI) / 180;
const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));

/** Presets: the views a colour-and-trim review walks through. `flakes` looks at a point on the
 *  bonnet (y = 0.92 m at z = 1.3 m, meshes/car.glb) from 12 cm, 15 deg off the mirror direction
 *  of the showroom's key light (azimuth 40, elevation 55: its mirror image about the bonnet is at
 *  azimuth -140, elevation 55), where flakes sparkle. With a 12 deg field a 680 px high view
 *  spans 25 mm: 27 000 px/m, so a 10-18 um flake covers 0.27-0.49 px, above the renderer's
 *  0.25 px threshold for drawing flakes (server/render/lod.py FLAKE_MIN_PX). */
export const CAMERA_PRESETS = {
  front34: { label: 'Front ¾', camera: { ...DEFAULT_CAMERA } },
  side: { label: 'Side', camera: { azimuth_deg: 90, elevation_deg: 4, distance_m: 7.5, target_m: [0, 0.6, 0], fov_deg: 35 } },
  rear34: { label: 'Rear ¾', camera: { azimuth_deg: 145, elevation_deg: 12, distance_m: 6.5, target_m: [0, 0.6, 0], fov_deg: 35 } },
  top: { label: 'Top', camera: { azimuth_deg: 0, elevation_deg: 88, distance_m: 9, target_m: [0, 0.5, 0], fov_deg: 35 } },
  flakes: { label: 'Flake close-up', camera: { azimuth_deg: -140, elevation_deg: 40, distance_m: 0.12, target_m: [0.2, 0.92, 1.3], fov_deg: 12 } },
};

export function orbit(camera, dAzimuthDeg, dElevationDeg) {
  return {
    ...camera,
    azimuth_deg: ((camera.azimuth_deg + dAzimuthDeg + 540) % 360) - 180,
    elevation_deg: clamp(camera.elevation_deg + dElevationDeg, ...ELEVATION_RANGE_DEG),
  };
}

export function zoom(camera, factor) {
  return { ...camera, distance_m: clamp(camera.distance_m * factor, ...DISTANCE_RANGE_M) };
}

/**
 * Move the target in the view plane so the scene follows the pointer.
 *
 * @param {object} camera  SceneState camera
 * @param {number} dxPx, dyPx  pointer motion in CSS pixels (right, down positive)
 * @param {number} heightPx  view height in CSS pixels (the vertical fov spans it)
 */
export function pan(camera, dxPx, dyPx, heightPx) {
  const az = rad(camera.azimuth_deg), el = rad(camera.elevation_deg);
  // metres per pixel at the target's depth: the view height covers 2 d tan(fov/2)
  const mPerPx = (2 * camera.distance_m * Math.tan(rad(camera.fov_deg) / 2)) / Math.max(1, heightPx);
  const right = [Math.cos(az), 0, -Math.sin(az)];
  const up = [-Math.sin(el) * Math.sin(az), Math.cos(el), -Math.sin(el) * Math.cos(az)];
  const t = camera.target_m.map((v, i) => v - dxPx * mPerPx * right[i] + dyPx * mPerPx * up[i]);
  // keep the target near the car: 10 m around the origin, never under the floor
  return { ...camera, target_m: [clamp(t[0], -10, 10), clamp(t[1], 0, 5), clamp(t[2], -10, 10)] };
}

/** True when two cameras give the same view (to 0.01 deg / 1 mm). */
export function sameCamera(a, b) {
  const close = (x, y, tol) => Math.abs(x - y) <= tol;
  return close(a.azimuth_deg, b.azimuth_deg, 0.01) && close(a.elevation_deg, b.elevation_deg, 0.01)
    && close(a.distance_m, b.distance_m, 0.001) && close(a.fov_deg, b.fov_deg, 0.01)
    && a.target_m.every((v, i) => close(v, b.target_m[i], 0.001));
}
