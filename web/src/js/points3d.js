// The map's point cloud in three.js with orbit controls. /points is binary little-endian:
// a header, then float32 x, y, z per point (metres, map frame, z up), then uint8 r, g, b per point
// (api/openapi.yaml, MapPoints).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/OrbitControls.js';

export class PointsView {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: false });
    this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
    container.replaceChildren(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x111111);
    this.camera = new THREE.PerspectiveCamera(60, 1, 0.05, 500);
    this.camera.up.set(0, 0, 1);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.enableDamping = true;
    this.onResize = () => this.resize();
    window.addEventListener('resize', this.onResize);
    this.resize();
    const loop = () => { this.frameId = requestAnimationFrame(loop); this.controls.update(); this.renderer.render(this.scene, this.camera); };
    loop();
  }

  resize() {
    const w = this.container.clientWidth || 300, h = this.container.clientHeight || 240;
    this.renderer.setSize(w, h);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  /** Show the points of `buffer` (the server's `OKPT` layout, api/openapi.yaml MapPoints: a
   *  32-byte header with the count and the offsets of the planar xyz float32 and rgb uint8 blocks);
   *  returns how many. */
  load(buffer) {
    const view = new DataView(buffer);
    const magic = String.fromCharCode(view.getUint8(0), view.getUint8(1), view.getUint8(2), view.getUint8(3));
    if (buffer.byteLength < 32 || magic !== 'OKPT') throw new Error('not an okrobot points body (no OKPT header)');
    const n = view.getUint32(8, true);
    const xyz = view.getUint32(20, true), rgb = view.getUint32(24, true);
    if (xyz + n * 12 > buffer.byteLength || rgb + n * 3 > buffer.byteLength) throw new Error('points body is truncated');
    const pos = new Float32Array(n * 3), col = new Float32Array(n * 3);
    const box = new THREE.Box3();
    const v = new THREE.Vector3();
    for (let i = 0; i < n; i++) {
      const o = xyz + i * 12;
      v.set(view.getFloat32(o, true), view.getFloat32(o + 4, true), view.getFloat32(o + 8, true));
      pos.set([v.x, v.y, v.z], i * 3);
      const c = rgb + i * 3;
      col.set([view.getUint8(c) / 255, view.getUint8(c + 1) / 255, view.getUint8(c + 2) / 255], i * 3);
      box.expandByPoint(v);
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(pos, 3));
    geometry.setAttribute('color', new THREE.BufferAttribute(col, 3));
    const material = new THREE.PointsMaterial({ size: 0.03, vertexColors: true });
    this.scene.add(new THREE.Points(geometry, material));
    const center = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length() || 5;
    this.controls.target.copy(center);
    this.camera.position.set(center.x + size * 0.6, center.y - size * 0.6, center.z + size * 0.5);
    this.controls.update();
    return n;
  }

  dispose() {
    cancelAnimationFrame(this.frameId);
    window.removeEventListener('resize', this.onResize);
    this.controls.dispose();
    this.renderer.dispose();
  }
}
