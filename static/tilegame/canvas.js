// Canvas helpers of the tile game page (play.js): drawing a tile out of the atlas, rounded
// tiles, and the 8-neighbourhood a chain moves through.

// Draw atlas tile `tile` (index into the session's tiles) at (x, y), `size` pixels wide.
export function drawAtlasTile(g, atlasImage, atlas, tile, x, y, size) {
  if (!atlasImage || tile < 0) return;
  const sx = (tile % atlas.columns) * atlas.tile_size;
  const sy = Math.floor(tile / atlas.columns) * atlas.tile_size;
  g.drawImage(atlasImage, sx, sy, atlas.tile_size, atlas.tile_size, x, y, size, size);
}

export function roundRect(g, x, y, w, h, r) {
  g.beginPath();
  g.moveTo(x + r, y);
  g.arcTo(x + w, y, x + w, y + h, r);
  g.arcTo(x + w, y + h, x, y + h, r);
  g.arcTo(x, y + h, x, y, r);
  g.arcTo(x, y, x + w, y, r);
  g.closePath();
}

// Cells a and b (row-major indices on a board `cols` wide) touch, diagonals included.
export function adjacent(a, b, cols) {
  const dc = Math.abs((a % cols) - (b % cols));
  const dr = Math.abs(Math.floor(a / cols) - Math.floor(b / cols));
  return Math.max(dc, dr) === 1;
}
