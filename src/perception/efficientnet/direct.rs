//! EfficientNet-Lite0 written out directly: the fast forward pass that `shelfbot run` uses.
//!
//! Owns the NHWC f32 forward pass over the same weights file as the burn network
//! (`burn_net`): with channels last, every 1x1 convolution (expansion, projection, head) is
//! one matrix product `[pixels, cin] x [cin, cout]` (the `gemm` crate's sgemm, one thread per
//! call); the stem is an im2col (27 values per output pixel) and one product; the depthwise
//! 3x3 / 5x5 convolutions are hand loops whose inner loop runs over the contiguous channels.
//! Batch norms are already folded into the weights; bias, ReLU6 and the residual add are one
//! pass over each product's output; global average pooling ends it. A batch of crops is
//! stacked along the pixel axis, so the products of a batch are one call each; crops are split
//! into batches over rayon's pool (`RAYON_NUM_THREADS`).
//!
//! May depend on: (inside perception) efficientnet::weights, error; external crates gemm,
//! image, rayon.

use std::path::Path;

use image::RgbImage;
use rayon::prelude::*;

use super::weights::{layers, same_pad, ConvSpec, RawTensors, CLASSES, FEATURES};
use crate::perception::error::PerceptionError;

/// `out = x w`, all row-major: `x` is `m x k`, `w` is `k x n`, `out` is `m x n`.
fn matmul(x: &[f32], k: usize, w: &[f32], n: usize, out: &mut [f32]) {
    let m = x.len() / k.max(1);
    assert!(
        x.len() == m * k && w.len() == k * n && out.len() == m * n,
        "matmul shapes"
    );
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the slices hold exactly the row-major m x k, k x n and m x n matrices that the
    // strides describe (checked above), `out` is a unique borrow so it aliases neither input,
    // and `read_dst` is false, so `out`'s previous contents are never read.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            false,
            x.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// The shape of a batch of images, channels last: `data[((b * h + y) * w + x) * c + ch]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shape {
    n: usize,
    h: usize,
    w: usize,
    c: usize,
}

impl Shape {
    fn len(self) -> usize {
        self.n * self.h * self.w * self.c
    }
}

/// The first `n` values of a reused buffer, grown (never shrunk) as needed; callers overwrite
/// every value, so nothing is cleared.
fn room(buf: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if buf.len() < n {
        buf.resize(n, 0.0);
    }
    &mut buf[..n]
}

/// A 1x1 convolution (or the im2col'd stem) as a matrix: `w[cin][cout]`.
#[derive(Debug, Clone)]
struct Pointwise {
    w: Vec<f32>,
    b: Vec<f32>,
    cin: usize,
    cout: usize,
}

impl Pointwise {
    /// From an OIHW weight; the rows are in `(ky, kx, ci)` order, as the stem's im2col
    /// writes its patches (for a 1x1 convolution simply `ci`).
    fn new(spec: &ConvSpec, oihw: &[f32], b: Vec<f32>) -> Self {
        let k = spec.kernel;
        let cin = spec.cin * k * k;
        let mut w = vec![0f32; cin * spec.cout];
        for o in 0..spec.cout {
            for ci in 0..spec.cin {
                for t in 0..k * k {
                    w[(t * spec.cin + ci) * spec.cout + o] = oihw[(o * spec.cin + ci) * k * k + t];
                }
            }
        }
        Pointwise {
            w,
            b,
            cin,
            cout: spec.cout,
        }
    }

    /// `out = x w + b`, plus the residual `add` (same shape as `out`), then ReLU6 if `relu6`.
    fn apply(&self, x: &[f32], out: &mut [f32], add: Option<&[f32]>, relu6: bool) {
        matmul(x, self.cin, &self.w, self.cout, out);
        for (r, row) in out.chunks_exact_mut(self.cout).enumerate() {
            for (o, b) in row.iter_mut().zip(&self.b) {
                *o += b;
            }
            if let Some(a) = add {
                for (o, a) in row.iter_mut().zip(&a[r * self.cout..(r + 1) * self.cout]) {
                    *o += a;
                }
            }
            if relu6 {
                for o in row.iter_mut() {
                    *o = o.clamp(0.0, 6.0);
                }
            }
        }
    }
}

/// A depthwise k x k convolution with TF `SAME` padding: `w[ky * k + kx][c]`.
#[derive(Debug, Clone)]
struct Depthwise {
    w: Vec<f32>,
    b: Vec<f32>,
    c: usize,
    k: usize,
    stride: usize,
}

/// Channels accumulated in registers at once by the depthwise kernel.
const LANES: usize = 16;

/// The taps of one output pixel that fall inside the image: (input row, input offset,
/// weight offset); at most 5 x 5.
struct Taps {
    list: [(usize, usize, usize); 25],
    len: usize,
}

/// One output row of a depthwise convolution: the input rows `(ky, row)` that exist for it.
struct DwRow<'a> {
    inputs: &'a [(usize, &'a [f32])],
    in_w: usize,
    pad_left: usize,
}

impl Depthwise {
    fn new(spec: &ConvSpec, w_c1kk: &[f32], b: Vec<f32>) -> Self {
        let (c, k) = (spec.cout, spec.kernel);
        let mut w = vec![0f32; k * k * c];
        for ch in 0..c {
            for t in 0..k * k {
                w[t * c + ch] = w_c1kk[ch * k * k + t];
            }
        }
        Depthwise {
            w,
            b,
            c,
            k,
            stride: spec.stride,
        }
    }

    /// The taps of output pixel `ox` of row `g`.
    #[inline(always)]
    fn taps(&self, g: &DwRow<'_>, ox: usize) -> Taps {
        let (c, k) = (self.c, self.k);
        let mut t = Taps {
            list: [(0, 0, 0); 25],
            len: 0,
        };
        for (r, &(ky, _)) in g.inputs.iter().enumerate() {
            for kx in 0..k {
                let Some(ix) = (ox * self.stride + kx)
                    .checked_sub(g.pad_left)
                    .filter(|&ix| ix < g.in_w)
                else {
                    continue;
                };
                if t.len < t.list.len() {
                    t.list[t.len] = (r, ix * c, (ky * k + kx) * c);
                    t.len += 1;
                }
            }
        }
        t
    }

    /// One output row (`ow` pixels of `c` channels), bias and ReLU6 included: the channels
    /// [`LANES`] at a time, every tap accumulated before the store.
    #[inline(always)]
    fn row(&self, g: &DwRow<'_>, out: &mut [f32]) {
        let c = self.c;
        for (ox, o) in out.chunks_exact_mut(c).enumerate() {
            let taps = self.taps(g, ox);
            let taps = &taps.list[..taps.len];
            let mut c0 = 0;
            while c0 + LANES <= c {
                let mut acc = [0f32; LANES];
                acc.copy_from_slice(&self.b[c0..c0 + LANES]);
                for &(r, io, wo) in taps {
                    let i = &g.inputs[r].1[io + c0..io + c0 + LANES];
                    let w = &self.w[wo + c0..wo + c0 + LANES];
                    for j in 0..LANES {
                        acc[j] += i[j] * w[j];
                    }
                }
                for j in 0..LANES {
                    o[c0 + j] = acc[j].clamp(0.0, 6.0);
                }
                c0 += LANES;
            }
            for (ch, v) in o.iter_mut().enumerate().skip(c0) {
                let mut acc = self.b[ch];
                for &(r, io, wo) in taps {
                    acc += g.inputs[r].1[io + ch] * self.w[wo + ch];
                }
                *v = acc.clamp(0.0, 6.0);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn row_avx512(&self, g: &DwRow<'_>, out: &mut [f32]) {
        self.row(g, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn row_avx2(&self, g: &DwRow<'_>, out: &mut [f32]) {
        self.row(g, out);
    }

    /// One output row, with the widest vectors the CPU has.
    fn row_dispatch(&self, g: &DwRow<'_>, out: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports the feature `row_avx512` is compiled for (checked).
                unsafe { self.row_avx512(g, out) };
                return;
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports the feature `row_avx2` is compiled for (checked).
                unsafe { self.row_avx2(g, out) };
                return;
            }
        }
        self.row(g, out);
    }

    /// The output shape for input `x`.
    fn out_shape(&self, x: Shape) -> Shape {
        Shape {
            h: x.h.div_ceil(self.stride),
            w: x.w.div_ceil(self.stride),
            ..x
        }
    }

    /// `out` (of [`Depthwise::out_shape`]) from `data` (of shape `x`).
    fn apply(&self, x: Shape, data: &[f32], out: &mut [f32]) {
        let (k, s, c) = (self.k, self.stride, self.c);
        let o = self.out_shape(x);
        let (pad_top, _) = same_pad(x.h, k, s);
        let (pad_left, _) = same_pad(x.w, k, s);
        let image_in = x.h * x.w * c;
        let mut inputs = Vec::with_capacity(k);
        for (b, out_img) in out.chunks_exact_mut(o.h * o.w * c).enumerate() {
            let img = &data[b * image_in..(b + 1) * image_in];
            for (oy, out) in out_img.chunks_exact_mut(o.w * c).enumerate() {
                inputs.clear();
                inputs.extend((0..k).filter_map(|ky| {
                    let iy = (oy * s + ky).checked_sub(pad_top).filter(|&iy| iy < x.h)?;
                    Some((ky, &img[iy * x.w * c..(iy + 1) * x.w * c]))
                }));
                let g = DwRow {
                    inputs: &inputs,
                    in_w: x.w,
                    pad_left,
                };
                self.row_dispatch(&g, out);
            }
        }
    }
}

/// One MBConv block.
#[derive(Debug, Clone)]
struct Block {
    expand: Option<Pointwise>,
    depthwise: Depthwise,
    project: Pointwise,
    residual: bool,
}

/// The reused buffers of one forward pass.
#[derive(Default)]
struct Buffers {
    /// The block input (and, after a block, its output).
    x: Vec<f32>,
    /// The expansion's output.
    mid: Vec<f32>,
    /// The depthwise output.
    dw: Vec<f32>,
    /// The projection's output.
    y: Vec<f32>,
}

impl Block {
    /// Runs the block on `bufs.x` (shape `x`); the output is left in `bufs.x`.
    fn apply(&self, x: Shape, bufs: &mut Buffers) -> Shape {
        let Buffers { x: xb, mid, dw, y } = bufs;
        let input = &xb[..x.len()];
        let (dw_in, dw_shape) = match &self.expand {
            Some(e) => {
                let m = Shape { c: e.cout, ..x };
                e.apply(input, room(mid, m.len()), None, true);
                (&mid[..m.len()], m)
            }
            None => (input, x),
        };
        let d = self.depthwise.out_shape(dw_shape);
        self.depthwise.apply(dw_shape, dw_in, room(dw, d.len()));
        let out = Shape {
            c: self.project.cout,
            ..d
        };
        let add = self.residual.then_some(input);
        self.project
            .apply(&dw[..d.len()], room(y, out.len()), add, false);
        std::mem::swap(xb, y);
        out
    }
}

/// The stem's im2col: each output pixel's 3x3x3 patch (TF `SAME` padding, stride 2), in
/// (ky, kx, ci) order.
fn im2col_stem(x: Shape, data: &[f32], k: usize, s: usize, out: &mut Vec<f32>) -> Shape {
    let o = Shape {
        n: x.n,
        h: x.h.div_ceil(s),
        w: x.w.div_ceil(s),
        c: k * k * x.c,
    };
    let (pad_top, _) = same_pad(x.h, k, s);
    let (pad_left, _) = same_pad(x.w, k, s);
    let c = x.c;
    for (p, patch) in room(out, o.len()).chunks_exact_mut(o.c).enumerate() {
        patch.fill(0.0);
        let (b, oy, ox) = (p / (o.h * o.w), p / o.w % o.h, p % o.w);
        for ky in 0..k {
            let Some(iy) = (oy * s + ky).checked_sub(pad_top).filter(|&v| v < x.h) else {
                continue;
            };
            for kx in 0..k {
                let Some(ix) = (ox * s + kx).checked_sub(pad_left).filter(|&v| v < x.w) else {
                    continue;
                };
                let src = ((b * x.h + iy) * x.w + ix) * c;
                let dst = (ky * k + kx) * c;
                patch[dst..dst + c].copy_from_slice(&data[src..src + c]);
            }
        }
    }
    o
}

/// One image's feature map, channels last: `data[(y * w + x) * c + ch]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMap {
    /// Rows.
    pub h: usize,
    /// Columns.
    pub w: usize,
    /// Channels.
    pub c: usize,
    /// `h * w * c` values.
    pub data: Vec<f32>,
}

/// EfficientNet-Lite0, channels last, on the CPU without burn (same weights, same features
/// within float rounding).
#[derive(Debug, Clone)]
pub struct Lite0Direct {
    stem: Pointwise,
    stem_kernel: usize,
    stem_stride: usize,
    blocks: Vec<Block>,
    head: Pointwise,
    fc: Pointwise,
}

/// The network input of square crops of one size, channels last, `(x - 127) / 128`.
fn input(crops: &[RgbImage], out: &mut Vec<f32>) -> Result<Shape, PerceptionError> {
    let s = crops.first().map_or(0, RgbImage::width) as usize;
    out.clear();
    for c in crops {
        if c.width() as usize != s || c.height() as usize != s || s == 0 {
            return Err(PerceptionError::Model(format!(
                "EfficientNet-Lite0: crops of one batch must share one square size ({s} px), got {}x{}",
                c.width(),
                c.height()
            )));
        }
        out.extend(c.as_raw().iter().map(|&v| (f32::from(v) - 127.0) / 128.0));
    }
    Ok(Shape {
        n: crops.len(),
        h: s,
        w: s,
        c: 3,
    })
}

impl Lite0Direct {
    /// Loads the converted weights (`models/efficientnet-lite0.safetensors`).
    ///
    /// ```no_run
    /// use shelfbot::perception::efficientnet::Lite0Direct;
    /// let net = Lite0Direct::load(std::path::Path::new("models/efficientnet-lite0.safetensors"))?;
    /// let crop = image::RgbImage::from_pixel(160, 160, image::Rgb([200, 30, 30]));
    /// assert_eq!(net.features(&[crop], 8)?[0].len(), 1280);
    /// # Ok::<(), shelfbot::perception::PerceptionError>(())
    /// ```
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        let mut raw = RawTensors::read(path)?;
        let spec = layers();
        let pointwise = |raw: &mut RawTensors, spec: &ConvSpec| {
            let (w, b) = raw.take_conv(spec)?;
            Ok::<_, PerceptionError>(Pointwise::new(spec, &w, b))
        };
        let stem = pointwise(&mut raw, &spec.stem)?;
        let mut blocks = Vec::with_capacity(spec.blocks.len());
        for b in &spec.blocks {
            let expand = match &b.expand {
                Some(e) => Some(pointwise(&mut raw, e)?),
                None => None,
            };
            let (w, bias) = raw.take_conv(&b.depthwise)?;
            blocks.push(Block {
                expand,
                depthwise: Depthwise::new(&b.depthwise, &w, bias),
                project: pointwise(&mut raw, &b.project)?,
                residual: b.residual,
            });
        }
        let head = pointwise(&mut raw, &spec.head)?;
        let fc_w = raw.take("fc.weight", &[CLASSES, FEATURES])?;
        let fc_b = raw.take("fc.bias", &[CLASSES])?;
        raw.finish()?;
        let fc_spec = ConvSpec {
            name: "fc".into(),
            cout: CLASSES,
            cin: FEATURES,
            kernel: 1,
            stride: 1,
            groups: 1,
        };
        Ok(Lite0Direct {
            stem,
            stem_kernel: spec.stem.kernel,
            stem_stride: spec.stem.stride,
            blocks,
            head,
            fc: Pointwise::new(&fc_spec, &fc_w, fc_b),
        })
    }

    /// The stem convolution of a batch into `bufs.x`; the shape of its output.
    fn stem_into(&self, crops: &[RgbImage], bufs: &mut Buffers) -> Result<Shape, PerceptionError> {
        let x = input(crops, &mut bufs.mid)?;
        let cols = im2col_stem(
            x,
            &bufs.mid,
            self.stem_kernel,
            self.stem_stride,
            &mut bufs.dw,
        );
        let x = Shape {
            c: self.stem.cout,
            ..cols
        };
        self.stem.apply(
            &bufs.dw[..cols.len()],
            room(&mut bufs.x, x.len()),
            None,
            true,
        );
        Ok(x)
    }

    /// The pooled features of one batch, on the calling thread.
    fn forward(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, PerceptionError> {
        let mut bufs = Buffers::default();
        let mut x = self.stem_into(crops, &mut bufs)?;
        for b in &self.blocks {
            x = b.apply(x, &mut bufs);
        }
        let h = Shape {
            c: self.head.cout,
            ..x
        };
        let head = room(&mut bufs.y, h.len());
        self.head.apply(&bufs.x[..x.len()], head, None, true);
        let pixels = (x.h * x.w).max(1);
        Ok(head
            .chunks_exact(pixels * FEATURES)
            .map(|img| {
                let mut f = vec![0f32; FEATURES];
                for px in img.chunks_exact(FEATURES) {
                    for (a, v) in f.iter_mut().zip(px) {
                        *a += v;
                    }
                }
                f.iter_mut().for_each(|a| *a /= pixels as f32);
                f
            })
            .collect())
    }

    /// The 1280 pooled features of each crop (square crops of one size: anything else is an
    /// error), at most `batch` crops per forward pass, the batches spread over rayon's
    /// threads.
    pub fn features(
        &self,
        crops: &[RgbImage],
        batch: usize,
    ) -> Result<Vec<Vec<f32>>, PerceptionError> {
        if let Some(first) = crops.first() {
            // one size for the whole call, whichever way it is split into batches
            input(std::slice::from_ref(first), &mut Vec::new())?;
            if let Some(c) = crops.iter().find(|c| c.dimensions() != first.dimensions()) {
                return Err(PerceptionError::Model(format!(
                    "EfficientNet-Lite0: crops of one call must share one square size ({} px), got {}x{}",
                    first.width(),
                    c.width(),
                    c.height()
                )));
            }
        }
        let threads = rayon::current_num_threads().max(1);
        let chunk = crops.len().div_ceil(threads).clamp(1, batch.max(1));
        let parts = crops
            .par_chunks(chunk)
            .map(|c| self.forward(c))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(parts.into_iter().flatten().collect())
    }

    /// The outputs of the MBConv blocks listed in `taps` (indices 0..16, ascending) for one
    /// square image, channels last: the intermediate feature maps a detection head reads
    /// (block 10 is the last stride-16 block, 112 channels; block 15 the last stride-32
    /// block, 320 channels). Runs on the calling thread; the head convolution is skipped.
    ///
    /// ```
    /// use shelfbot::perception::efficientnet::Lite0Direct;
    /// let net = Lite0Direct::load(std::path::Path::new("models/efficientnet-lite0.safetensors"))?;
    /// let img = image::RgbImage::from_pixel(224, 224, image::Rgb([200, 30, 30]));
    /// let maps = net.feature_maps(&img, &[10, 15])?;
    /// assert_eq!((maps[0].h, maps[0].w, maps[0].c), (14, 14, 112));
    /// assert_eq!((maps[1].h, maps[1].w, maps[1].c), (7, 7, 320));
    /// # Ok::<(), shelfbot::perception::PerceptionError>(())
    /// ```
    pub fn feature_maps(
        &self,
        image: &RgbImage,
        taps: &[usize],
    ) -> Result<Vec<FeatureMap>, PerceptionError> {
        if taps.windows(2).any(|t| t[0] >= t[1]) || taps.iter().any(|&t| t >= self.blocks.len()) {
            return Err(PerceptionError::Model(format!(
                "EfficientNet-Lite0 feature taps {taps:?}: need ascending block indices below {}",
                self.blocks.len()
            )));
        }
        let mut bufs = Buffers::default();
        let mut x = self.stem_into(std::slice::from_ref(image), &mut bufs)?;
        let mut maps = Vec::with_capacity(taps.len());
        for (i, b) in self
            .blocks
            .iter()
            .enumerate()
            .take(taps.last().map_or(0, |t| t + 1))
        {
            x = b.apply(x, &mut bufs);
            if taps.contains(&i) {
                maps.push(FeatureMap {
                    h: x.h,
                    w: x.w,
                    c: x.c,
                    data: bufs.x[..x.len()].to_vec(),
                });
            }
        }
        Ok(maps)
    }

    /// ImageNet logits (1000 per crop) of square crops of one size.
    pub fn logits(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, PerceptionError> {
        let f = self.features(crops, 8)?;
        Ok(f.iter()
            .map(|f| {
                let mut l = vec![0f32; CLASSES];
                self.fc.apply(f, &mut l, None, false);
                l
            })
            .collect())
    }
}
