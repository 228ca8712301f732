// The 2-D map on a canvas: occupancy.png (or the grid drawn in the same colours when the picture
// is missing) with pan (drag, arrow keys), zoom (wheel, pinch, +/-), markers, and map coordinates
// for clicks from /grid (resolution, origin, width, height).
const COLORS = { 0: [250, 250, 250], 1: [40, 40, 48], 2: [176, 180, 190] };

function b64bytes(text) {
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

export class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.image = null;          // HTMLImageElement or canvas
    this.frame = null;          // {origin:{x,y}, ppm, height}: image pixel <-> map metres
    this.scale = 1; this.tx = 0; this.ty = 0;
    this.markers = [];          // [{x, y, label, color}]
    this.path = [];             // [{x, y}] planned path, map frame
    this.trail = [];            // [{x, y}] where the robot has been (live poses), map frame
    this.robot = null;          // {x, y, yaw} in the map frame
    this.picks = [];
    this.picker = null;
    this.pointers = new Map();
    this.bind();
  }

  hasFrame() { return !!this.frame; }

  async setMap({ pngUrl, grid }) {
    let image = null;
    if (pngUrl) {
      image = new Image();
      image.src = pngUrl;
      await image.decode();
    } else if (grid) {
      image = this.gridImage(grid);
    }
    this.image = image;
    this.frame = null;
    if (grid && image) {
      const res = grid.resolution;
      const origin = Array.isArray(grid.origin) ? { x: grid.origin[0], y: grid.origin[1] } : grid.origin;
      // occupancy.png covers the grid, north (+y) up: pixels per metre from the widths.
      const ppm = image.width / (grid.width * res);
      this.frame = { origin, ppm, height: image.height };
    }
    this.resize();
    this.fit();
  }

  gridImage(grid) {
    const cells = b64bytes(grid.cells);
    const c = document.createElement('canvas');
    c.width = grid.width; c.height = grid.height;
    const g = c.getContext('2d');
    const data = g.createImageData(grid.width, grid.height);
    for (let j = 0; j < grid.height; j++) {
      for (let i = 0; i < grid.width; i++) {
        const rgb = COLORS[cells[j * grid.width + i]] || COLORS[2];
        const p = ((grid.height - 1 - j) * grid.width + i) * 4;  // row 0 of the grid is south
        data.data.set([...rgb, 255], p);
      }
    }
    g.putImageData(data, 0, 0);
    return c;
  }

  toMap(px, py) {
    const f = this.frame;
    return { x: f.origin.x + px / f.ppm, y: f.origin.y + (f.height - py) / f.ppm };
  }
  /** Page (CSS) coordinates of map point (x, y) as drawn now: for tests and tooltips. */
  clientPoint(x, y) {
    const { px, py } = this.toPixel(x, y);
    const r = this.canvas.getBoundingClientRect();
    const css = r.width / this.canvas.width;
    return { x: r.left + (px * this.scale + this.tx) * css, y: r.top + (py * this.scale + this.ty) * css };
  }
  toPixel(x, y) {
    const f = this.frame;
    return { px: (x - f.origin.x) * f.ppm, py: f.height - (y - f.origin.y) * f.ppm };
  }

  resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    if (r.width === 0) return;
    this.canvas.width = Math.round(r.width * dpr);
    this.canvas.height = Math.round(r.height * dpr);
    this.draw();
  }

  fit() {
    if (!this.image) return this.draw();
    const s = Math.min(this.canvas.width / this.image.width, this.canvas.height / this.image.height);
    this.scale = s;
    this.tx = (this.canvas.width - this.image.width * s) / 2;
    this.ty = (this.canvas.height - this.image.height * s) / 2;
    this.draw();
  }

  zoom(factor, cx = this.canvas.width / 2, cy = this.canvas.height / 2) {
    const s = Math.min(50, Math.max(0.05, this.scale * factor));
    const k = s / this.scale;
    this.tx = cx - (cx - this.tx) * k;
    this.ty = cy - (cy - this.ty) * k;
    this.scale = s;
    this.draw();
  }

  pan(dx, dy) { this.tx += dx; this.ty += dy; this.draw(); }

  /** Resolve with two map points the user clicks; `first` is called after the first one. */
  pickTwo(first) {
    this.picks = [];
    return new Promise((resolve) => { this.picker = { resolve, first }; this.draw(); });
  }

  draw() {
    const g = this.ctx;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.fillStyle = '#b0b4be';
    g.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.image) {
      g.fillStyle = '#333';
      g.font = `${14 * (window.devicePixelRatio || 1)}px system-ui`;
      g.fillText('No map picture yet', 12, 24);
      return;
    }
    g.setTransform(this.scale, 0, 0, this.scale, this.tx, this.ty);
    g.imageSmoothingEnabled = false;
    g.drawImage(this.image, 0, 0);
    if (!this.frame) return;
    const r = 6 / this.scale;
    const dot = (x, y, color, label) => {
      const { px, py } = this.toPixel(x, y);
      g.fillStyle = color;
      g.beginPath(); g.arc(px, py, r, 0, Math.PI * 2); g.fill();
      if (label) { g.font = `${12 / this.scale}px system-ui`; g.fillStyle = '#000'; g.fillText(label, px + r, py - r); }
    };
    for (const m of this.markers) dot(m.x, m.y, m.color || '#d0312d', m.label);
    const line = (points, color, dash) => {
      if (points.length < 2) return;
      g.strokeStyle = color; g.lineWidth = 3 / this.scale;
      g.setLineDash(dash.map((d) => d / this.scale));
      g.beginPath();
      points.forEach((p, k) => { const q = this.toPixel(p.x, p.y); if (k) g.lineTo(q.px, q.py); else g.moveTo(q.px, q.py); });
      g.stroke();
      g.setLineDash([]);
    };
    line(this.path, '#e07b00', [8, 5]);
    line(this.trail, '#1c7c3c', []);
    if (this.robot) {
      const q = this.toPixel(this.robot.x, this.robot.y);
      const len = 14 / this.scale;
      g.strokeStyle = '#1c7c3c'; g.lineWidth = 3 / this.scale;
      g.beginPath(); g.moveTo(q.px, q.py);
      g.lineTo(q.px + Math.cos(this.robot.yaw || 0) * len, q.py - Math.sin(this.robot.yaw || 0) * len); g.stroke();
      dot(this.robot.x, this.robot.y, '#1c7c3c', 'robot');
    }
    if (this.picks.length) {
      dot(this.picks[0].x, this.picks[0].y, '#1f5fbf', 'robot');
      if (this.picks[1]) {
        const a = this.toPixel(this.picks[0].x, this.picks[0].y), b = this.toPixel(this.picks[1].x, this.picks[1].y);
        g.strokeStyle = '#1f5fbf'; g.lineWidth = 3 / this.scale;
        g.beginPath(); g.moveTo(a.px, a.py); g.lineTo(b.px, b.py); g.stroke();
        dot(this.picks[1].x, this.picks[1].y, '#1f5fbf', 'faces');
      }
    }
  }

  bind() {
    const c = this.canvas;
    let moved = 0;
    const local = (e) => {
      const r = c.getBoundingClientRect();
      const dpr = c.width / r.width;
      return { x: (e.clientX - r.left) * dpr, y: (e.clientY - r.top) * dpr };
    };
    c.addEventListener('pointerdown', (e) => { c.setPointerCapture(e.pointerId); this.pointers.set(e.pointerId, local(e)); moved = 0; });
    c.addEventListener('pointermove', (e) => {
      if (!this.pointers.has(e.pointerId)) return;
      const p = local(e);
      const prev = this.pointers.get(e.pointerId);
      if (this.pointers.size === 2) {
        const [a, b] = [...this.pointers.values()];
        const other = a === prev ? b : a;
        const d0 = Math.hypot(prev.x - other.x, prev.y - other.y), d1 = Math.hypot(p.x - other.x, p.y - other.y);
        if (d0 > 0) this.zoom(d1 / d0, (p.x + other.x) / 2, (p.y + other.y) / 2);
      } else {
        this.pan(p.x - prev.x, p.y - prev.y);
      }
      moved += Math.abs(p.x - prev.x) + Math.abs(p.y - prev.y);
      this.pointers.set(e.pointerId, p);
    });
    const up = (e) => {
      const was = this.pointers.get(e.pointerId);
      this.pointers.delete(e.pointerId);
      if (was && moved < 6 && this.picker && this.frame) this.click(was);
    };
    c.addEventListener('pointerup', up);
    c.addEventListener('pointercancel', (e) => this.pointers.delete(e.pointerId));
    c.addEventListener('wheel', (e) => { e.preventDefault(); const p = local(e); this.zoom(e.deltaY < 0 ? 1.15 : 1 / 1.15, p.x, p.y); }, { passive: false });
    c.addEventListener('keydown', (e) => {
      const step = 40;
      const keys = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      if (keys[e.key]) { e.preventDefault(); this.pan(...keys[e.key]); }
      else if (e.key === '+' || e.key === '=') { e.preventDefault(); this.zoom(1.25); }
      else if (e.key === '-') { e.preventDefault(); this.zoom(0.8); }
    });
    window.addEventListener('resize', () => this.resize());
  }

  click(p) {
    const px = (p.x - this.tx) / this.scale, py = (p.y - this.ty) / this.scale;
    const m = this.toMap(px, py);
    this.picks.push(m);
    this.draw();
    if (this.picks.length === 1) this.picker.first?.(m);
    else { const { resolve } = this.picker; this.picker = null; resolve([this.picks[0], this.picks[1]]); }
  }
}
