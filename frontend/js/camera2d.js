// Label yaw <-> arrow angle in the image. A label's yaw is a world-frame angle about world z (the
// robot's wrist yaw; x axis = yaw 0), the arrow on screen is an image angle atan2(dv, du). The image
// direction of a world direction d seen at pixel (u, v) is, for any depth,
//   (fx (d_x - x_n d_z), fy (d_y - y_n d_z)),  d = R_camera_world d_world, x_n = (u - cx) / fx, ...
// (the derivative of the pinhole projection; lens distortion is ignored, it barely turns arrows).

/** @param {{K: number[][], T_world_camera: number[][]}|null} camera the scan's camera (contract form) */
export class YawMapper {
  constructor(camera) {
    this.ok = Boolean(camera?.K && camera?.T_world_camera);
    if (!this.ok) return;
    const K = camera.K;
    const T = camera.T_world_camera;
    if (K.length !== 3 || T.length < 3) throw new Error(`expected K 3x3 and T_world_camera 4x4, got ${JSON.stringify(camera)}`);
    this.fx = K[0][0];
    this.fy = K[1][1];
    this.cx = K[0][2];
    this.cy = K[1][2];
    // R_camera_world = R_world_camera^T: row i of R_cw is column i of R_wc
    this.R = [0, 1, 2].map((i) => [T[0][i], T[1][i], T[2][i]]);
  }

  /** Image direction {u, v} (unnormalised) of the world direction (cos yaw, sin yaw, 0) at pixel (u, v). */
  _image(u, v, yaw) {
    const dw = [Math.cos(yaw), Math.sin(yaw), 0];
    const d = this.R.map((row) => row[0] * dw[0] + row[1] * dw[1] + row[2] * dw[2]);
    const xn = (u - this.cx) / this.fx;
    const yn = (v - this.cy) / this.fy;
    return { u: this.fx * (d[0] - xn * d[2]), v: this.fy * (d[1] - yn * d[2]) };
  }

  /** Arrow angle in the image (radians, atan2(dv, du)) of a label with world yaw `yaw` at (u, v). */
  toImage(u, v, yaw) {
    if (!this.ok) return yaw;
    const d = this._image(u, v, yaw);
    return Math.atan2(d.v, d.u);
  }

  /** World yaw of a label at (u, v) whose arrow points at image angle `angle`. */
  fromImage(u, v, angle) {
    if (!this.ok) return angle;
    const a = this._image(u, v, 0);
    const b = this._image(u, v, Math.PI / 2);
    const w = { u: Math.cos(angle), v: Math.sin(angle) };
    const cross = (p) => p.u * w.v - p.v * w.u;
    // cos t * cross(a) + sin t * cross(b) = 0  ->  the image direction is parallel to w
    let yaw = Math.atan2(-cross(a), cross(b));
    const d = this._image(u, v, yaw);
    if (d.u * w.u + d.v * w.v < 0) yaw += Math.PI;
    return Math.atan2(Math.sin(yaw), Math.cos(yaw));
  }

  /** +1 when increasing the world yaw turns the arrow clockwise on screen at (u, v), else -1. */
  clockwise(u, v) {
    if (!this.ok) return 1;
    const a = this._image(u, v, 0);
    const b = this._image(u, v, Math.PI / 2);
    return a.u * b.v - a.v * b.u >= 0 ? 1 : -1;
  }
}
