// Motion-capture view: 3D skeleton (cylinder bones, joint spheres) on a floor
// grid, an orbit camera that follows the character and never goes below the floor,
// and the root's trail.  Models with direction / speed labels are steered with the
// arrow keys, WASD or a gamepad (../inputs/steering.js).
// Frame payload: float32 (P, 3) world positions, Y up (hello.setup).

import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";
import { attachSteering } from "../inputs/steering.js";

const TRAIL = 600;   // root positions kept in the trail
const TRACK = 3000;  // root positions kept for view.track (tests, curious users)
const MAX_POLAR = Math.PI / 2 - 0.08;   // the camera stays above the floor: at least ~5 degrees up

export function createView(stage, hello, api) {
  const setup = hello.setup;
  const parents = setup.parents;
  const P = parents.length;
  const scale = 1.7 / (setup.height || 1.0);     // metres, roughly

  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
  renderer.setSize(stage.clientWidth, stage.clientHeight);
  renderer.domElement.id = "mocap-canvas";
  stage.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x1b1e26);
  scene.fog = new THREE.Fog(0x1b1e26, 14, 45);
  const camera = new THREE.PerspectiveCamera(45, stage.clientWidth / stage.clientHeight, 0.05, 200);
  camera.position.set(3.2, 2.0, 4.2);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 0.9, 0);
  controls.enableDamping = true;
  controls.maxPolarAngle = MAX_POLAR;
  controls.minDistance = 0.8;
  controls.maxDistance = 40;
  controls.update();

  scene.add(new THREE.HemisphereLight(0xdde6ff, 0x30303a, 1.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(3, 6, 2);
  scene.add(sun);

  // floor: a textured plane (a mesh clips reliably on every WebGL backend; long grid lines may not)
  const tex = (() => {
    const c = document.createElement("canvas");
    c.width = c.height = 128;
    const g = c.getContext("2d");
    g.fillStyle = "#262a35";
    g.fillRect(0, 0, 128, 128);
    g.strokeStyle = "#4a5266";
    g.lineWidth = 3;
    g.strokeRect(0, 0, 128, 128);
    const t = new THREE.CanvasTexture(c);
    t.wrapS = t.wrapT = THREE.RepeatWrapping;
    t.repeat.set(60, 60);
    t.anisotropy = 4;
    t.colorSpace = THREE.SRGBColorSpace;
    return t;
  })();
  const grid = new THREE.Mesh(new THREE.PlaneGeometry(60, 60), new THREE.MeshBasicMaterial({ map: tex }));
  grid.rotation.x = -Math.PI / 2;
  scene.add(grid);

  const boneIdx = [];
  for (let j = 0; j < P; j++) if (parents[j] >= 0) boneIdx.push(j);
  const boneMat = new THREE.MeshStandardMaterial({ color: 0xe8b04a, roughness: 0.6 });
  const jointMat = new THREE.MeshStandardMaterial({ color: 0x6fa8ff, roughness: 0.5 });
  const bones = new THREE.InstancedMesh(new THREE.CylinderGeometry(0.022, 0.022, 1, 8), boneMat, boneIdx.length);
  const joints = new THREE.InstancedMesh(new THREE.SphereGeometry(0.032, 10, 8), jointMat, P);
  bones.frustumCulled = false;
  joints.frustumCulled = false;
  scene.add(bones, joints);

  const trailPos = new Float32Array(TRAIL * 3);
  const trailGeom = new THREE.BufferGeometry();
  trailGeom.setAttribute("position", new THREE.BufferAttribute(trailPos, 3));
  trailGeom.setDrawRange(0, 0);
  const trail = new THREE.Line(trailGeom, new THREE.LineBasicMaterial({ color: 0x49c46e }));
  trail.frustumCulled = false;
  scene.add(trail);
  let trailN = 0;

  let floorY = null;
  let pts = null;
  let fresh = false;
  const m4 = new THREE.Matrix4();
  const a = new THREE.Vector3(), b = new THREE.Vector3(), mid = new THREE.Vector3(), dir = new THREE.Vector3();
  const up = new THREE.Vector3(0, 1, 0);
  const q = new THREE.Quaternion();
  const s = new THREE.Vector3();
  const root = new THREE.Vector3();
  const lastRoot = new THREE.Vector3();
  let haveRoot = false;

  function point(i, out) {
    return out.set(pts[3 * i] * scale, pts[3 * i + 1] * scale - floorY, pts[3 * i + 2] * scale);
  }

  function applyPose() {
    for (let j = 0; j < P; j++) {
      point(j, a);
      m4.makeTranslation(a.x, a.y, a.z);
      joints.setMatrixAt(j, m4);
    }
    boneIdx.forEach((j, k) => {
      point(j, a);
      point(parents[j], b);
      dir.subVectors(a, b);
      const len = dir.length();
      mid.addVectors(a, b).multiplyScalar(0.5);
      q.setFromUnitVectors(up, len > 1e-9 ? dir.divideScalar(len) : up);
      s.set(1, Math.max(len, 1e-6), 1);
      m4.compose(mid, q, s);
      bones.setMatrixAt(k, m4);
    });
    joints.instanceMatrix.needsUpdate = true;
    bones.instanceMatrix.needsUpdate = true;
    point(0, root);
    // trail on the floor
    if (trailN === 0 || root.distanceTo(new THREE.Vector3(trailPos[3 * (trailN - 1)], root.y, trailPos[3 * (trailN - 1) + 2])) > 0.02) {
      if (trailN === TRAIL) { trailPos.copyWithin(0, 3); trailN -= 1; }
      trailPos.set([root.x, 0.005, root.z], 3 * trailN);
      trailN += 1;
      trailGeom.setDrawRange(0, trailN);
      trailGeom.attributes.position.needsUpdate = true;
    }
    // camera follows the character: move target and camera by the root's horizontal step
    if (haveRoot) {
      const dx = root.x - lastRoot.x, dz = root.z - lastRoot.z;
      camera.position.x += dx; camera.position.z += dz;
      controls.target.x += dx; controls.target.z += dz;
    } else {
      controls.target.set(root.x, 0.9, root.z);
      camera.position.set(root.x + 3.2, 2.0, root.z + 4.2);
      haveRoot = true;
    }
    lastRoot.copy(root);
    grid.position.set(Math.round(root.x), 0, Math.round(root.z));   // whole cells: the pattern stays put
    track.push([root.x, root.z]);
    poses.push(Array.from(pts));
    if (track.length > TRACK) { track.shift(); poses.shift(); }
  }
  const track = [], poses = [];   // root (x, z) and every joint, per drawn pose

  function resize() {
    renderer.setSize(stage.clientWidth, stage.clientHeight);
    camera.aspect = stage.clientWidth / stage.clientHeight;
    camera.updateProjectionMatrix();
  }
  window.addEventListener("resize", resize);

  function loop() {
    if (fresh) { applyPose(); fresh = false; }
    controls.update();
    if (camera.position.y < 0.05) camera.position.y = 0.05;   // and never under the floor, whatever the target
    renderer.render(scene, camera);
    view.rendered += 1;
    requestAnimationFrame(loop);
  }

  const view = {
    rendered: 0,
    debug: () => ({ cam: camera.position.toArray(), target: controls.target.toArray(), root: root.toArray(), grid: grid.position.toArray(), floorY, scale }),
    track,
    poses,
    steering: null,
    /** Page coordinates (CSS px) of every joint as drawn now. */
    screenPoints() {
      const r = renderer.domElement.getBoundingClientRect();
      const out = [], v = new THREE.Vector3();
      camera.updateMatrixWorld();
      for (let j = 0; j < P && pts; j++) {
        point(j, v).project(camera);
        out.push([r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height, v.z]);
      }
      return out;
    },
    canvas: renderer.domElement,
    frame(m, payload) {
      pts = new Float32Array(payload);
      if (pts.length !== 3 * P) return;
      if (floorY === null) {
        let lo = Infinity;
        for (let j = 0; j < P; j++) lo = Math.min(lo, pts[3 * j + 1] * scale);
        floorY = lo;
      }
      fresh = true;
    },
  };
  if (hello.inputs && hello.inputs.steering) view.steering = attachSteering(api, hello);
  requestAnimationFrame(loop);
  return view;
}
