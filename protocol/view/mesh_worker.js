// The live view's mesh worker: fetches and reads the skin off the page's
// main thread, so a 200,000-triangle update never stalls the page (its
// numbers, its buttons, an orbit by mouse or touch). The typed arrays are
// transferred, not copied.
//   in:  { id, url, token }
//   out: { id, result } (fetchSkin's answer) or { id, error }
import { fetchSkin } from './ply.js';

self.onmessage = async ({ data: { id, url, token } }) => {
  try {
    const result = await fetchSkin(url, token);
    const transfer = [result.position?.buffer, result.index?.buffer, result.body].filter(Boolean);
    self.postMessage({ id, result }, transfer);
  } catch (error) {
    self.postMessage({ id, error: String(error.message || error) });
  }
};
