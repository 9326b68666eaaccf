//! Counter-based noise: every random number is a pure function of
//! (seed, purpose, step, [sub-stream], smaller tag, larger tag, image).
//!
//! Philox4x32-10 (Salmon et al., SC'11) is applied to a counter built from the two tags and the
//! periodic image, under a key derived from (seed, purpose, step). Results therefore do not depend
//! on thread count, storage order or domain decomposition (ARCHITECTURE.md, invariant 3).

use crate::particles::Tag;
use crate::simd::{Lanes, wide};
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_philox::{Philox, philox4x32_10, splitmix64};
use std::convert::Infallible;

/// What a noise stream is for; each purpose is an independent family of streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Pair noise ξ_ij of the solute equation, Eq. (8).
    Solute = 1,
    /// Brownian-bridge refinement of the solute noise (MODEL §4.5).
    SoluteBridge = 2,
    /// Pair noise of the momentum equation, Eqs. (26)–(27).
    Velocity = 3,
    /// Initial thermal velocities.
    InitialVelocity = 4,
    /// Split displacements, Eq. (32).
    Split = 5,
    /// Merge placements (the Boltzmann choice of where a merged particle goes, MODEL §8).
    Merge = 6,
}

/// Largest tag the pair counter can encode (45 bits: 3.5×10¹³ particles ever created).
pub const MAX_TAG: Tag = (1 << 45) - 1;

/// One stream family: a Philox key for (seed, purpose, step[, node]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stream {
    key: [u32; 2],
}

impl Stream {
    /// The stream of `purpose` at `step` for `seed`.
    pub fn new(seed: u64, purpose: Purpose, step: u64) -> Self {
        let k = splitmix64(splitmix64(splitmix64(seed) ^ purpose as u64) ^ step);
        Self {
            key: [k as u32, (k >> 32) as u32],
        }
    }

    /// The Philox key of this stream.
    #[inline]
    pub fn key(&self) -> [u32; 2] {
        self.key
    }

    /// An independent sub-stream, e.g. node `node` of a Brownian-bridge tree.
    pub fn substream(self, node: u64) -> Self {
        let k0 = u64::from(self.key[0]) | (u64::from(self.key[1]) << 32);
        let k = splitmix64(k0 ^ splitmix64(node));
        Self {
            key: [k as u32, (k >> 32) as u32],
        }
    }

    /// The random stream of one pair (see [`pair_counter`]); draw normals with [`PairRng::normal`].
    #[inline]
    pub fn pair(&self, counter: u128) -> PairRng {
        PairRng(Philox::new(self.key, counter))
    }

    /// Four random words for particle `tag`, block `k`.
    #[inline]
    pub fn particle_words(&self, tag: Tag, k: u32) -> [u32; 4] {
        philox4x32_10([tag as u32, (tag >> 32) as u32, k, 0xFFFF_FFFF], self.key)
    }
}

/// Pair streams evaluated together by [`PairWords::fill`] (lane-parallel Philox).
pub const LANES: usize = 16;

/// Round multipliers and key bumps of Philox4x32 (Random123; as in `rand_philox`).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// Philox4x32-10 of [`LANES`] independent counters at once, structure of arrays: `c[w][l]` is
/// counter word `w` of lane `l` on entry and output word `w` on exit. Each lane computes exactly
/// `philox4x32_10` of its own counter (tested). Integer arithmetic only, so a wider build of the
/// same loop gives the same words.
#[inline(always)]
fn philox_lanes(c: &mut [[u32; LANES]; 4], mut key: [u32; 2]) {
    let [mut x0, mut x1, mut x2, mut x3] = *c;
    for r in 0..10 {
        if r > 0 {
            key[0] = key[0].wrapping_add(PHILOX_W0);
            key[1] = key[1].wrapping_add(PHILOX_W1);
        }
        let mut n = [[0u32; LANES]; 4];
        for l in 0..LANES {
            let p0 = u64::from(x0[l]) * u64::from(PHILOX_M0);
            let p1 = u64::from(x2[l]) * u64::from(PHILOX_M1);
            n[0][l] = (p1 >> 32) as u32 ^ x1[l] ^ key[0];
            n[1][l] = x2[l].wrapping_mul(PHILOX_M1);
            n[2][l] = (p0 >> 32) as u32 ^ x3[l] ^ key[1];
            n[3][l] = x0[l].wrapping_mul(PHILOX_M0);
        }
        [x0, x1, x2, x3] = n;
    }
    *c = [x0, x1, x2, x3];
}

/// The first one or two Philox blocks of up to [`LANES`] pair streams, computed together
/// ([`PairWords::fill`]); [`PairWords::rng`] continues each lane exactly like [`Stream::pair`],
/// and [`PairWords::normals`] gives the first normals of all lanes at once.
#[derive(Debug, Clone)]
pub struct PairWords {
    /// Structure of arrays: `words[w][l]` is word `w` (block `w / 4`) of lane `l`.
    words: [[u32; LANES]; 8],
    /// The lanes' counters, as words (structure of arrays like `words`).
    ctr: [[u32; LANES]; 4],
    blocks: u32,
    key: [u32; 2],
}

impl Default for PairWords {
    fn default() -> Self {
        Self {
            words: [[0; LANES]; 8],
            ctr: [[0; LANES]; 4],
            blocks: 0,
            key: [0; 2],
        }
    }
}

impl PairWords {
    /// Compute the first `blocks` (1 or 2) blocks of the streams of `stream` at `counters`
    /// (at most [`LANES`]; lanes past `counters.len()` hold unused words).
    #[inline]
    pub fn fill(&mut self, stream: &Stream, counters: &[u128], blocks: u32) {
        debug_assert!(counters.len() <= LANES);
        let mut ctr = [[0u32; LANES]; 4];
        for (l, &k) in counters.iter().enumerate() {
            ctr[0][l] = k as u32;
            ctr[1][l] = (k >> 32) as u32;
            ctr[2][l] = (k >> 64) as u32;
            ctr[3][l] = (k >> 96) as u32;
        }
        self.fill_words(stream, &ctr, blocks);
    }

    /// [`PairWords::fill`] with the lanes' counters given as words, `ctr[w][l]` = word `w`
    /// (little-endian) of lane `l`'s counter (see [`pair_counter_words`]).
    #[inline]
    pub fn fill_words(&mut self, stream: &Stream, ctr: &[[u32; LANES]; 4], blocks: u32) {
        debug_assert!((1..=2).contains(&blocks));
        // (The Philox lanes in 256-bit registers take about half the instructions of SSE2.)
        wide(Fill {
            words: self,
            stream,
            ctr,
            blocks,
        });
    }

    /// The body of [`PairWords::fill_words`], written so that the compiler vectorises the lanes.
    #[inline(always)]
    fn fill_generic(&mut self, stream: &Stream, ctr: &[[u32; LANES]; 4], blocks: u32) {
        self.key = stream.key;
        self.blocks = blocks;
        self.ctr = *ctr;
        let mut c = *ctr;
        philox_lanes(&mut c, stream.key);
        self.words[..4].copy_from_slice(&c);
        if blocks == 2 {
            // The counter + 1 (128-bit, little-endian words).
            let mut c = *ctr;
            let mut carry = [1u32; LANES];
            for w in c.iter_mut() {
                for l in 0..LANES {
                    let (s, o) = w[l].overflowing_add(carry[l]);
                    w[l] = s;
                    carry[l] = u32::from(o);
                }
            }
            philox_lanes(&mut c, stream.key);
            self.words[4..].copy_from_slice(&c);
        }
    }

    /// The stream of lane `l`.
    #[inline]
    pub fn rng(&self, l: usize) -> LaneRng<'_> {
        LaneRng {
            words: &self.words,
            lane: l,
            len: 4 * self.blocks,
            pos: 0,
            key: self.key,
            counter: (0..4).fold(0u128, |k, w| k | (u128::from(self.ctr[w][l]) << (32 * w))),
            extra: [0; 4],
            extra_block: 0,
        }
    }

    /// The first `K` standard normals of each of the first `n` lanes (`normals[q][l]`), exactly
    /// as `K` calls of [`LaneRng::normal`] on [`PairWords::rng`]`(l)` give them; needs
    /// 2K ≤ 4 × `blocks` buffered words.
    ///
    /// All lanes go through the ziggurat's fast path together (one layer test per normal, on
    /// words 2q and 2q + 1); a lane where some test fails (~1 % per normal) is redone one normal at
    /// a time by its [`LaneRng`], which takes the slow path at the same word.
    #[inline(always)]
    pub fn normals<const K: usize>(&self, n: usize) -> [[f64; LANES]; K] {
        debug_assert!(2 * K as u32 <= 4 * self.blocks && n <= LANES);
        let mut out = [[0.0; LANES]; K];
        let mut ok = [true; LANES];
        for (q, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (&self.words[2 * q], &self.words[2 * q + 1]);
            for l in 0..LANES {
                let (x, fast) = zig_fast(u64::from(lo[l]) | (u64::from(hi[l]) << 32));
                o[l] = x;
                ok[l] &= fast;
            }
        }
        for l in 0..n {
            if !ok[l] {
                let mut rng = self.rng(l);
                for o in out.iter_mut() {
                    o[l] = rng.normal();
                }
            }
        }
        out
    }
}

/// [`PairWords::fill`] as lane work for [`wide`].
struct Fill<'a> {
    words: &'a mut PairWords,
    stream: &'a Stream,
    ctr: &'a [[u32; LANES]; 4],
    blocks: u32,
}

impl Lanes for Fill<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        self.words.fill_generic(self.stream, self.ctr, self.blocks);
    }
}

/// The ziggurat's fast path on 64 random bits (`rand_distr`'s `ziggurat` for the standard
/// normal): layer i = the low 8 bits, u = the top 52 bits as a uniform in [−1, 1); x = u·x_i is
/// the normal when |x| < x_{i+1} (the second value), otherwise the slow path must decide.
#[inline(always)]
fn zig_fast(bits: u64) -> (f64, bool) {
    let i = (bits & 0xff) as usize;
    // (bits >> 12) as the fraction of a float in [2, 4), minus 3: uniform in [−1, 1).
    let u = f64::from_bits((bits >> 12) | (1024u64 << 52)) - 3.0;
    let x = u * ZIG_NORM_X[i];
    (x, x.abs() < ZIG_NORM_X[i + 1])
}

/// Layer edges of the 256-layer normal ziggurat: `ZIG_NORM_X` of `rand_distr` 0.6
/// (`src/ziggurat_tables.rs`, MIT/Apache-2.0, generated by its `ziggurat_tables.py`), copied so that
/// the fast path can run inline; `LaneRng::normal` is tested against `rand_distr` itself.
#[rustfmt::skip]
#[allow(clippy::excessive_precision, clippy::unreadable_literal)]
static ZIG_NORM_X: [f64; 257] = [
    3.910757959537090045, 3.654152885361008796, 3.449278298560964462, 3.320244733839166074,
    3.224575052047029100, 3.147889289517149969, 3.083526132001233044, 3.027837791768635434,
    2.978603279880844834, 2.934366867207854224, 2.894121053612348060, 2.857138730872132548,
    2.822877396825325125, 2.790921174000785765, 2.760944005278822555, 2.732685359042827056,
    2.705933656121858100, 2.680514643284522158, 2.656283037575502437, 2.633116393630324570,
    2.610910518487548515, 2.589575986706995181, 2.569035452680536569, 2.549221550323460761,
    2.530075232158516929, 2.511544441625342294, 2.493583041269680667, 2.476149939669143318,
    2.459208374333311298, 2.442725318198956774, 2.426670984935725972, 2.411018413899685520,
    2.395743119780480601, 2.380822795170626005, 2.366237056715818632, 2.351967227377659952,
    2.337996148795031370, 2.324308018869623016, 2.310888250599850036, 2.297723348901329565,
    2.284800802722946056, 2.272108990226823888, 2.259637095172217780, 2.247375032945807760,
    2.235313384928327984, 2.223443340090905718, 2.211756642882544366, 2.200245546609647995,
    2.188902771624720689, 2.177721467738641614, 2.166695180352645966, 2.155817819875063268,
    2.145083634046203613, 2.134487182844320152, 2.124023315687815661, 2.113687150684933957,
    2.103474055713146829, 2.093379631137050279, 2.083399693996551783, 2.073530263516978778,
    2.063767547809956415, 2.054107931648864849, 2.044547965215732788, 2.035084353727808715,
    2.025713947862032960, 2.016433734904371722, 2.007240830558684852, 1.998132471356564244,
    1.989106007615571325, 1.980158896898598364, 1.971288697931769640, 1.962493064942461896,
    1.953769742382734043, 1.945116560006753925, 1.936531428273758904, 1.928012334050718257,
    1.919557336591228847, 1.911164563769282232, 1.902832208548446369, 1.894558525668710081,
    1.886341828534776388, 1.878180486290977669, 1.870072921069236838, 1.862017605397632281,
    1.854013059758148119, 1.846057850283119750, 1.838150586580728607, 1.830289919680666566,
    1.822474540091783224, 1.814703175964167636, 1.806974591348693426, 1.799287584547580199,
    1.791640986550010028, 1.784033659547276329, 1.776464495522344977, 1.768932414909077933,
    1.761436365316706665, 1.753975320315455111, 1.746548278279492994, 1.739154261283669012,
    1.731792314050707216, 1.724461502945775715, 1.717160915015540690, 1.709889657069006086,
    1.702646854797613907, 1.695431651932238548, 1.688243209434858727, 1.681080704722823338,
    1.673943330923760353, 1.666830296159286684, 1.659740822855789499, 1.652674147080648526,
    1.645629517902360339, 1.638606196773111146, 1.631603456932422036, 1.624620582830568427,
    1.617656869570534228, 1.610711622367333673, 1.603784156023583041, 1.596873794420261339,
    1.589979870021648534, 1.583101723393471438, 1.576238702733332886, 1.569390163412534456,
    1.562555467528439657, 1.555733983466554893, 1.548925085471535512, 1.542128153226347553,
    1.535342571438843118, 1.528567729435024614, 1.521803020758293101, 1.515047842773992404,
    1.508301596278571965, 1.501563685112706548, 1.494833515777718391, 1.488110497054654369,
    1.481394039625375747, 1.474683555695025516, 1.467978458615230908, 1.461278162507407830,
    1.454582081885523293, 1.447889631277669675, 1.441200224845798017, 1.434513276002946425,
    1.427828197027290358, 1.421144398672323117, 1.414461289772464658, 1.407778276843371534,
    1.401094763676202559, 1.394410150925071257, 1.387723835686884621, 1.381035211072741964,
    1.374343665770030531, 1.367648583594317957, 1.360949343030101844, 1.354245316759430606,
    1.347535871177359290, 1.340820365893152122, 1.334098153216083604, 1.327368577624624679,
    1.320630975217730096, 1.313884673146868964, 1.307128989027353860, 1.300363230327433728,
    1.293586693733517645, 1.286798664489786415, 1.279998415710333237, 1.273185207661843732,
    1.266358287014688333, 1.259516886060144225, 1.252660221891297887, 1.245787495544997903,
    1.238897891102027415, 1.231990574742445110, 1.225064693752808020, 1.218119375481726552,
    1.211153726239911244, 1.204166830140560140, 1.197157747875585931, 1.190125515422801650,
    1.183069142678760732, 1.175987612011489825, 1.168879876726833800, 1.161744859441574240,
    1.154581450355851802, 1.147388505416733873, 1.140164844363995789, 1.132909248648336975,
    1.125620459211294389, 1.118297174115062909, 1.110938046009249502, 1.103541679420268151,
    1.096106627847603487, 1.088631390649514197, 1.081114409698889389, 1.073554065787871714,
    1.065948674757506653, 1.058296483326006454, 1.050595664586207123, 1.042844313139370538,
    1.035040439828605274, 1.027181966030751292, 1.019266717460529215, 1.011292417434978441,
    1.003256679539591412, 0.995156999629943084, 0.986990747093846266, 0.978755155288937750,
    0.970447311058864615, 0.962064143217605250, 0.953602409875572654, 0.945058684462571130,
    0.936429340280896860, 0.927710533396234771, 0.918898183643734989, 0.909987953490768997,
    0.900975224455174528, 0.891855070726792376, 0.882622229578910122, 0.873271068082494550,
    0.863795545546826915, 0.854189171001560554, 0.844444954902423661, 0.834555354079518752,
    0.824512208745288633, 0.814306670128064347, 0.803929116982664893, 0.793369058833152785,
    0.782615023299588763, 0.771654424216739354, 0.760473406422083165, 0.749056662009581653,
    0.737387211425838629, 0.725446140901303549, 0.713212285182022732, 0.700661841097584448,
    0.687767892786257717, 0.674499822827436479, 0.660822574234205984, 0.646695714884388928,
    0.632072236375024632, 0.616896989996235545, 0.601104617743940417, 0.584616766093722262,
    0.567338257040473026, 0.549151702313026790, 0.529909720646495108, 0.509423329585933393,
    0.487443966121754335, 0.463634336771763245, 0.437518402186662658, 0.408389134588000746,
    0.375121332850465727, 0.335737519180459465, 0.286174591747260509, 0.215241895913273806,
    0.000000000000000000,
];

/// One lane of [`PairWords`]: serves the buffered words, then (rarely: ziggurat rejections)
/// further blocks of the same stream, so its words are exactly those of [`Stream::pair`] at the
/// lane's counter (tested).
#[derive(Debug, Clone)]
pub struct LaneRng<'a> {
    words: &'a [[u32; LANES]; 8],
    lane: usize,
    len: u32,
    pos: u32,
    key: [u32; 2],
    counter: u128,
    extra: [u32; 4],
    /// Block (from the stream's start) held in `extra`; 0 = none (block 0 is always buffered).
    extra_block: u32,
}

impl LaneRng<'_> {
    /// Next standard normal (ziggurat), as [`PairRng::normal`]: the ziggurat's fast path (taken
    /// ~99 % of the time) inline on the buffered words, exactly as `rand_distr` computes it; any
    /// other case is handed to `rand_distr` at the same word, which then redoes the same test and
    /// goes on as usual — so the numbers are `rand_distr`'s (tested).
    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        let p = self.pos;
        if p + 2 <= self.len {
            let lo = u64::from(self.words[p as usize & 7][self.lane]);
            let hi = u64::from(self.words[(p + 1) as usize & 7][self.lane]);
            let (x, fast) = zig_fast(lo | (hi << 32));
            if fast {
                self.pos = p + 2;
                return x;
            }
        }
        self.normal_slow()
    }

    /// The rest of the ziggurat (`rand_distr`), from the current word.
    #[cold]
    #[inline(never)]
    fn normal_slow(&mut self) -> f64 {
        self.sample(StandardNormal)
    }

    #[inline]
    fn word(&mut self) -> u32 {
        let p = self.pos;
        self.pos += 1;
        if p < self.len {
            self.words[p as usize & 7][self.lane]
        } else {
            self.beyond(p)
        }
    }

    /// Word `p` past the buffered blocks.
    #[cold]
    fn beyond(&mut self, p: u32) -> u32 {
        let block = p / 4;
        if self.extra_block != block {
            let k = self.counter.wrapping_add(u128::from(block));
            self.extra = philox4x32_10(
                [
                    k as u32,
                    (k >> 32) as u32,
                    (k >> 64) as u32,
                    (k >> 96) as u32,
                ],
                self.key,
            );
            self.extra_block = block;
        }
        self.extra[(p % 4) as usize]
    }
}

impl rand::TryRng for LaneRng<'_> {
    type Error = Infallible;

    #[inline]
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok(self.word())
    }

    #[inline]
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        // Same convention as `Philox::next_u64`: two consecutive words, low first.
        let lo = u64::from(self.word());
        let hi = u64::from(self.word());
        Ok(lo | (hi << 32))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(4) {
            let w = self.word().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

/// Noise orientation and Philox counter of the pair (a, b) seen through `image` (of b, from a):
/// (+1, counter of (tag_a, tag_b, image)) if tag_a < tag_b, else (−1, counter of
/// (tag_b, tag_a, −image)). The pair noise is +ξ on the smaller tag (Eq. (8)).
#[inline]
pub fn oriented_pair_counter(tag_a: Tag, tag_b: Tag, image: [i8; 3]) -> (f64, u128) {
    if tag_a < tag_b {
        (1.0, pair_counter(tag_a, tag_b, image))
    } else {
        (
            -1.0,
            pair_counter(tag_b, tag_a, [-image[0], -image[1], -image[2]]),
        )
    }
}

/// Philox block counter of a tag pair (a < b) seen through `image` (of b, from a).
///
/// Little-endian words: [block index (0, incremented by the stream), a_lo, b_lo,
/// a_hi (13 bits) | b_hi (13 bits) << 13 | image code (0..27) << 26].
#[inline]
pub fn pair_counter(a: Tag, b: Tag, image: [i8; 3]) -> u128 {
    debug_assert!(a < b && b <= MAX_TAG);
    let code = (image[0] + 1) as u32 + 3 * (image[1] + 1) as u32 + 9 * (image[2] + 1) as u32;
    let hi = ((a >> 32) as u32 & 0x1FFF) | (((b >> 32) as u32 & 0x1FFF) << 13) | (code << 26);
    (u128::from(a as u32) << 32) | (u128::from(b as u32) << 64) | (u128::from(hi) << 96)
}

/// [`pair_counter`] as its four little-endian words (word 0, the block index, is 0), with the
/// orientation of [`oriented_pair_counter`]: for filling [`PairWords::fill_words`] directly.
#[inline]
pub fn oriented_pair_counter_words(tag_a: Tag, tag_b: Tag, image: [i8; 3]) -> (f64, [u32; 3]) {
    let (orient, a, b, s) = if tag_a < tag_b {
        (1.0, tag_a, tag_b, image)
    } else {
        (-1.0, tag_b, tag_a, [-image[0], -image[1], -image[2]])
    };
    debug_assert!(a < b && b <= MAX_TAG);
    let code = (s[0] + 1) as u32 + 3 * (s[1] + 1) as u32 + 9 * (s[2] + 1) as u32;
    let hi = ((a >> 32) as u32 & 0x1FFF) | (((b >> 32) as u32 & 0x1FFF) << 13) | (code << 26);
    (orient, [a as u32, b as u32, hi])
}

/// The private stream of one pair at one step.
#[derive(Debug, Clone)]
pub struct PairRng(Philox);

impl PairRng {
    /// Next standard normal (ziggurat).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        self.0.sample(StandardNormal)
    }
}

/// Uniform in (0, 1) from one word: (w + ½)·2⁻³².
#[inline]
pub fn unit(w: u32) -> f64 {
    (f64::from(w) + 0.5) * (1.0 / 4_294_967_296.0)
}

/// Two independent standard normals from two words (Box–Muller).
#[inline]
pub fn normal_pair(w0: u32, w1: u32) -> [f64; 2] {
    let r = (-2.0 * unit(w0).ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * unit(w1)).sin_cos();
    [r * c, r * s]
}

/// One standard normal from two words (the cosine branch of Box–Muller).
#[inline]
pub fn normal(w0: u32, w1: u32) -> f64 {
    (-2.0 * unit(w0).ln()).sqrt() * (std::f64::consts::TAU * unit(w1)).cos()
}

/// Four independent standard normals from one Philox block.
#[inline]
pub fn normals4(w: [u32; 4]) -> [f64; 4] {
    let [a, b] = normal_pair(w[0], w[1]);
    let [c, d] = normal_pair(w[2], w[3]);
    [a, b, c, d]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_seed_purpose_step_and_pair() {
        let draw = |s: Stream, a, b, img| s.pair(pair_counter(a, b, img)).normal();
        let s = Stream::new(1, Purpose::Solute, 7);
        let base = draw(s, 3, 9, [0; 3]);
        assert_ne!(base, draw(Stream::new(2, Purpose::Solute, 7), 3, 9, [0; 3]));
        assert_ne!(
            base,
            draw(Stream::new(1, Purpose::Velocity, 7), 3, 9, [0; 3])
        );
        assert_ne!(base, draw(Stream::new(1, Purpose::Solute, 8), 3, 9, [0; 3]));
        assert_ne!(base, draw(s, 3, 10, [0; 3]));
        assert_ne!(base, draw(s, 3, 9, [1, 0, 0]));
        assert_ne!(base, draw(s.substream(1), 3, 9, [0; 3]));
        assert_ne!(base, draw(s, 3 + (1 << 32), 9 + (1 << 33), [0; 3]));
        assert_eq!(base, draw(Stream::new(1, Purpose::Solute, 7), 3, 9, [0; 3]));
    }

    #[test]
    fn batched_streams_equal_plain_streams() {
        // Lane-parallel Philox and the buffered stream give the words (and normals) of the plain
        // per-pair stream, also past the buffered blocks.
        let s = Stream::new(9, Purpose::Velocity, 3);
        let counters: Vec<u128> = (0..LANES as u64 - 3)
            .map(|t| pair_counter(t, 5 * t + 1 + (t << 40), [1, -1, 0]))
            .collect();
        let mut words = PairWords::default();
        words.fill(&s, &counters, 2);
        for (l, &c) in counters.iter().enumerate() {
            let mut plain = s.pair(c);
            let mut lane = words.rng(l);
            for _ in 0..40 {
                assert_eq!(lane.normal().to_bits(), plain.normal().to_bits());
            }
            let mut block = [0u32; 4];
            block.copy_from_slice(&philox4x32_10(
                [
                    c as u32,
                    (c >> 32) as u32,
                    (c >> 64) as u32,
                    (c >> 96) as u32,
                ],
                s.key(),
            ));
            let mut one = PairWords::default();
            one.fill(&s, &counters, 1);
            let mut lane = one.rng(l);
            let got: Vec<u32> = (0..4).map(|_| lane.word()).collect();
            assert_eq!(got, block);
            let mut plain = s.pair(c);
            let mut lane = one.rng(l);
            for _ in 0..40 {
                assert_eq!(lane.normal().to_bits(), plain.normal().to_bits());
            }
        }
    }

    #[test]
    fn counter_words_are_the_counter() {
        for (a, b, img) in [
            (3u64, 9u64, [0i8, 0, 0]),
            (9, 3, [1, -1, 0]),
            (5 + (1 << 40), 7 + (1 << 33), [-1, 1, 1]),
            (MAX_TAG - 1, MAX_TAG, [1, 1, -1]),
        ] {
            let (o, c) = oriented_pair_counter(a, b, img);
            let (ow, w) = oriented_pair_counter_words(a, b, img);
            assert_eq!(o, ow);
            let k = (u128::from(w[0]) << 32) | (u128::from(w[1]) << 64) | (u128::from(w[2]) << 96);
            assert_eq!(c, k);
        }
    }

    #[test]
    fn inline_ziggurat_equals_rand_distr() {
        // 2×10⁵ lanes × 4 normals (1 and 2 buffered blocks): the slow path and the words past the
        // buffer are exercised many times.
        let s = Stream::new(11, Purpose::Solute, 5);
        let mut words = PairWords::default();
        for blocks in [1, 2] {
            for t in 0..12_500u64 {
                let counters: Vec<u128> = (0..LANES as u64)
                    .map(|l| pair_counter(16 * t + l, 16 * t + l + 1, [0; 3]))
                    .collect();
                words.fill(&s, &counters, blocks);
                // The batched first normals: 1 (one block), 3 (two blocks, the force pass).
                let first: Vec<[f64; 3]> = if blocks == 1 {
                    let [a] = words.normals::<1>(LANES);
                    (0..LANES).map(|l| [a[l], 0.0, 0.0]).collect()
                } else {
                    let [a, b, c] = words.normals::<3>(LANES);
                    (0..LANES).map(|l| [a[l], b[l], c[l]]).collect()
                };
                for (l, &c) in counters.iter().enumerate() {
                    let (mut lane, mut plain) = (words.rng(l), s.pair(c));
                    let batched = &first[l][..2 * blocks as usize - 1];
                    for q in 0..4 {
                        let x = plain.normal();
                        assert_eq!(lane.normal().to_bits(), x.to_bits());
                        if let Some(b) = batched.get(q) {
                            assert_eq!(b.to_bits(), x.to_bits());
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn normals_have_unit_moments() {
        // 4×10⁵ normals: the sample mean has σ = 1.6e-3, the variance σ = 2.2e-3, the fourth
        // moment σ ≈ 1.5e-2. Tolerances are 5σ.
        let s = Stream::new(42, Purpose::Solute, 0);
        let (mut m1, mut m2, mut m4, mut n) = (0.0, 0.0, 0.0, 0.0);
        for t in 0..100_000u64 {
            let mut rng = s.pair(pair_counter(t, t + 1, [0; 3]));
            let zig = [rng.normal(), rng.normal()];
            let bm = normals4(s.particle_words(t, 0));
            for x in zig.into_iter().chain(bm.into_iter().take(2)) {
                m1 += x;
                m2 += x * x;
                m4 += x * x * x * x;
                n += 1.0;
            }
        }
        let (m1, m2, m4) = (m1 / n, m2 / n, m4 / n);
        assert!(m1.abs() < 5.0 * 1.6e-3, "mean {m1}");
        assert!((m2 - 1.0).abs() < 5.0 * 2.2e-3, "variance {m2}");
        assert!((m4 - 3.0).abs() < 5.0 * 1.5e-2, "fourth moment {m4}");
    }
}
