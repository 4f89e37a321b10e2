// UMR Studio's segmentation worker: the viewer (app/src/viewer/segment_job.rs) starts it as a
// module worker and posts one job, { name, bytes, config }: the open episode as NPZ bytes and
// the teacher's settings as JSON. It loads the same wasm module as the page, runs the teacher
// off the page's thread and posts back
//   { kind: "progress", done, total }   between batches of frames,
//   { kind: "done", layers }            the layers as NPZ bytes (transferred), or
//   { kind: "error", message }          what went wrong (a bad episode, bad settings).
// Cancel terminates the worker. web/build.sh copies this file next to umr_web.js.
import init, { segment_episode_npz } from "./umr_web.js";

const ready = init();

self.onmessage = async (event) => {
  const { name, bytes, config } = event.data;
  try {
    await ready;
    const layers = segment_episode_npz(name, bytes, config, (done, total) => {
      self.postMessage({ kind: "progress", done, total });
      return true;
    });
    self.postMessage({ kind: "done", layers }, [layers.buffer]);
  } catch (error) {
    self.postMessage({ kind: "error", message: String(error && error.message || error) });
  }
};
