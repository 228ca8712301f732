// The map's point cloud in three.js with orbit controls. /points is binary little-endian
// records: float32 x, y, z (metres, map frame, z up) then uint8 r, g, b = 15 bytes per point
// (api/openapi.yaml); an `X-Point-Stride` header, when present, overrides the record size.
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

  /** Show the points of `buffer`; returns how many. */
  load(buffer, headers) {
    const stride = Number(headers?.get?.('x-point-stride')) || 15;
    const n = Math.floor(buffer.byteLength / stride);
    const view = new DataView(buffer);
    const pos = new Float32Array(n * 3), col = new Float32Array(n * 3);
    const box = new THREE.Box3();
    const v = new THREE.Vector3();
    for (let i = 0; i < n; i++) {
      const o = i * stride;
      v.set(view.getFloat32(o, true), view.getFloat32(o + 4, true), view.getFloat32(o + 8, true));
      pos.set([v.x, v.y, v.z], i * 3);
      col.set([view.getUint8(o + 12) / 255, view.getUint8(o + 13) / 255, view.getUint8(o + 14) / 255], i * 3);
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
