//! The 3D tow (docs/chains.md): every filament bundle a chain of capsules
//! from side bar to side bar over a cylindrical spreader bar, relaxed by
//! the same FIRE and damped dynamics as the 2D cross-section, through
//! [`Model`] with three degrees of freedom per node (x, y, z).
//!
//! A chain stands for n/N filaments, as a 2D particle does. Its segments
//! carry the tension (a constant one, or the strain model's, with the
//! dead weight's common extension solved at every evaluation), its nodes
//! a bending stiffness; capsules of different chains push on each other
//! and on the bar with line contacts integrated along the segments
//! ([`capsule`]). The chains' end nodes sit in the side bars' notches.

// The x, y, z components of the structure-of-arrays fields are indexed
// together: a loop over the component index reads best.
#![allow(clippy::needless_range_loop)]

pub mod build;
pub mod capsule;
pub mod cohesion;
pub mod friction;
pub mod observe;
pub mod search;

use capsule::{ChainSegment, Meet, V3, add_scaled, bar_point, dot, line_point, meet, sub};
use friction::ContactHistory;
use search::SegmentList;

use std::ops::Range;
use std::sync::Mutex;

use crate::force::law::Cohesion;
use crate::force::tangential::CundallStrack;
use crate::geometry::line::BarSide;
use crate::math::Real;
use crate::parallel::{self, Acc, Chunk};
use crate::solver::{Divergence, Dofs, Finish, Guard, MechanicalEnergy, Model};

/// How the segments carry tension (docs/chains.md §2).
#[derive(Clone, Debug, PartialEq)]
pub enum Axial {
    /// Every segment of chain i pulls with T_i whatever its length (the
    /// 2D constant model: a string under a given tension).
    Constant {
        /// T_i per chain, N.
        tension: Vec<Real>,
    },
    /// The 2D strain model along the chain (docs/chains.md §2.1): chain i
    /// of length L_i pulls with one tension T_i = c_i·max(0, L_i − ℓ),
    /// c_i = E A_i / (L_0 + L_e), along all its segments; ℓ = L_0 − ΔL is
    /// the natural length at which the chains carry the dead weight
    /// together (Σ_i T_i = load), solved at every evaluation. Exact
    /// wherever the tension is uniform along a chain (no friction), and
    /// stiff only in each chain's total length (c_i), not segment by
    /// segment.
    Strain {
        /// c_i per chain, N/m.
        stiffness: Vec<Real>,
        /// The weight the chains carry together, N.
        load: Real,
    },
    /// Elastic segments: segment s of chain i, of rest length w_s L_0
    /// (L_0 the sum of the rest lengths), pulls with
    /// (c_i / w_s)·max(0, l_s − w_s ℓ), c_i = E A_i / (L_0 + L_e), so the
    /// tension may vary along the chain. With a `load`, ℓ is the one at
    /// which the chains carry the dead weight (Σ_i T_i = load); without,
    /// ℓ = L_0 (a plain elastic rod with the rest lengths it was built
    /// with when L_e = 0). Each segment is as stiff as E A / l_s: the
    /// relaxation is slower than [`Axial::Strain`]'s.
    Elastic {
        /// c_i = E A_i / (L_0 + L_e) per chain, N/m.
        stiffness: Vec<Real>,
        /// The weight the chains carry together, N (None: ℓ = L_0).
        load: Option<Real>,
    },
}

/// A bar as the chains see it: a cylinder along x that no capsule
/// enters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bar {
    /// R, m.
    pub radius: Real,
    /// Its axis (y, z), m: the thesis's spreader bar's is (−R, 0), its top
    /// y = 0.
    pub axis: [Real; 2],
    /// The tow's side it touches: which way its surface turns under a
    /// sliding tow.
    pub side: BarSide,
    /// Contact stiffness per unit length of capsule, N/m².
    pub stiffness: Real,
    /// Contact damping per unit length, N·s/m².
    pub damping: Real,
    /// Cundall–Strack friction on the bar (docs/friction.md, "Friction in
    /// the chain model"): its stiffness and damping per unit length (N/m²,
    /// N·s/m²) and μ; None: frictionless.
    pub friction: Option<CundallStrack>,
    /// The sliding protocol (docs/friction.md, "Friction in the chain
    /// model"): the tow slides over the bar towards +z at this speed, m/s
    /// (the bar's surface turns under the clamped tow); 0: a still bar.
    pub slide_speed: Real,
}

impl Bar {
    /// The thesis's spreader bar of radius `radius`, frictionless and
    /// undamped, its contacts of `stiffness` per unit length.
    pub fn spreader(radius: Real, stiffness: Real) -> Self {
        Self {
            radius,
            axis: [-radius, 0.0],
            side: BarSide::Below,
            stiffness,
            damping: 0.0,
            friction: None,
            slide_speed: 0.0,
        }
    }

    /// The height of its side facing the tow (its top below the tow, its
    /// bottom above), m.
    pub fn apex(&self) -> Real {
        self.axis[0] + self.side.sign() * self.radius
    }

    /// The distance of p from its axis, m.
    #[inline(always)]
    fn reach_of(&self, p: V3) -> Real {
        (p[1] - self.axis[0]).hypot(p[2] - self.axis[1])
    }
}

/// The forces of the chain model, chosen once per run.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainLaw {
    /// The segments' tension.
    pub axial: Axial,
    /// Bending stiffness B_i = E I of each chain, N·m² (0: none).
    pub bending: Vec<Real>,
    /// Capsule–capsule stiffness per unit length, N/m².
    pub contact_stiffness: Real,
    /// Capsule–capsule damping per unit length, N·s/m².
    pub contact_damping: Real,
    /// Cundall–Strack friction between capsules (docs/friction.md,
    /// "Friction in the chain model"): its stiffness and damping per unit
    /// length (N/m², N·s/m²) and μ; None: frictionless.
    pub contact_friction: Option<CundallStrack>,
    /// Cohesion between capsules (docs/chains.md §3.2): every touching
    /// point pulls with s F_a per unit length, F_a (N/m) the mean contact
    /// force per unit length at the core of the tow over the top of the
    /// bar, refreshed by [`Model::refresh`]; None: no cohesion.
    pub cohesion: Option<Cohesion>,
    /// The bars (none for the analytic tests): the thesis's spreader bar,
    /// or a line of them (docs/lines.md).
    pub bars: Vec<Bar>,
    /// Virtual damping b_j per node, kg/s.
    pub virtual_damping: Vec<Real>,
    /// Quadrature points per segment of the line contacts.
    pub quadrature: usize,
    /// The node spacing's stiffness κ, N/m (docs/chains.md §2.1): every
    /// segment pulls with κ (l_s / w_s − L_c) more, which holds each
    /// node at its share w_s of its chain's length L_c. The uniform laws
    /// (constant, strain) have no other stiffness along a chain; 0: none.
    pub spacing: Real,
    /// Capsules touch only within this distance along z of the bar's top,
    /// m (None: everywhere, the physical choice; a window leaves out the
    /// free spans' contacts, as the 2D model does).
    pub contact_zone: Option<Real>,
}

/// A touching quadrature point of a face of the neighbour list
/// ([`ChainTow::for_each_touching`]).
#[derive(Clone, Copy, Debug)]
struct Touching {
    /// The face's index in the list.
    face: usize,
    /// The point's index along its segment.
    station: usize,
    /// The first node of the point's segment and of the segment of the
    /// other chain it meets.
    first: usize,
    second: usize,
    /// The point's share of its segment's length, halved (each pair of
    /// chains counts both ways), m.
    weight: Real,
    /// The radius of the point's chain, m.
    radius: Real,
    /// Where it meets the other segment's axis.
    point: capsule::LinePoint,
}

/// What [`Model::set_dissipation`] switches off and restores.
#[derive(Clone, Debug)]
struct SavedDissipation {
    /// The capsule contacts' damping, and their friction's.
    contact: (Real, Option<CundallStrack>),
    /// Every bar's damping and friction.
    bars: Vec<(Real, Option<CundallStrack>)>,
    /// The virtual damping per node.
    virtual_damping: Vec<Real>,
}

/// The 3D tow: nodes (structure of arrays), chains, law and neighbour list.
#[derive(Debug)]
pub struct ChainTow {
    /// Number of chains.
    pub chains: usize,
    /// Nodes per chain (every chain has the same stations).
    pub stations: usize,
    /// Node positions by component, m (node chain · stations + k).
    pub x: [Vec<Real>; 3],
    /// Node velocities, m/s.
    pub v: [Vec<Real>; 3],
    /// Node forces of the last evaluation, N.
    pub f: [Vec<Real>; 3],
    /// Node masses (scaled, docs/chains.md §5), kg.
    pub mass: Vec<Real>,
    /// 1/m (0 for the fixed nodes), 1/kg.
    pub inv_mass: Vec<Real>,
    /// Nodes held in place (the notches of the side bars).
    pub fixed: Vec<bool>,
    /// Capsule radius of each chain, m.
    pub radius: Vec<Real>,
    /// The filament bundle each chain stands for: its index in the paths
    /// it was built along (a 2D particle's id), chains being numbered in
    /// lateral order.
    pub filament: Vec<usize>,
    /// Rest length of each station's segment (stations − 1 of them), m:
    /// the lengths of the reference centre line as built. Their sum is L_0.
    pub rest_length: Vec<Real>,
    /// w_s = rest length / L_0 of each station's segment.
    pub rest_fraction: Vec<Real>,
    /// External loads on nodes (node, force in N): the analytic tests' tip loads.
    pub loads: Vec<(usize, V3)>,
    /// The forces.
    pub law: ChainLaw,
    /// The natural length ℓ of [`Axial::Strain`] and [`Axial::Elastic`], m.
    pub natural_length: Real,
    /// Tension of every segment at the last evaluation, N (chain · segments + k).
    pub tension: Vec<Real>,
    /// The bar's force on every segment at the last evaluation, N.
    pub bar_force: Vec<V3>,
    /// The bar friction's stretch at every quadrature point (segment ·
    /// quadrature + j): along the bar's axis x and round the bar, m.
    pub bar_stretch: Vec<[Real; 2]>,
    /// The capsule friction's stretches (empty without it).
    pub contact_history: ContactHistory,
    /// The work the sliding bar has done on the tow so far, J (the
    /// energy watch's non-conservative work).
    pub slide_work: Real,
    /// The relaxer's time step (the slip of a step is its speed × Δt), s.
    /// FIRE sets it at every step through [`Model::set_time_step`],
    /// damped dynamics at the start of its relaxation (set it by hand
    /// before calling `DampedDynamics::step` alone).
    pub time_step: Real,
    /// The segment pairs that may touch.
    pub list: SegmentList,
    /// Whether FIRE mixes the velocities in the mass metric
    /// ([`Model::mixes_in_mass_metric`]; docs/chains.md §2.3): true unless
    /// set otherwise (`chains.fire_mixing = "plain"`).
    pub mass_metric_mixing: bool,
    /// The plane z whose spread the relaxer watches and the runner
    /// measures: the main bar's apex, m (0: the thesis's spreader bar).
    pub watch_z: Real,
    chunks: Vec<Chunk>,
    /// The chains of each chunk of the parallel force pass.
    chain_chunks: Vec<Range<usize>>,
    /// Per-chunk force buffers, kept between evaluations.
    scratch: Mutex<Vec<Evaluation>>,
    /// τ of [`ChainTow::scale_masses`], once set.
    mass_scale: Option<Real>,
    /// The dissipative terms while they are switched off.
    saved_dissipation: Option<SavedDissipation>,
    /// The real contact stiffnesses while softened.
    saved_stiffness: Option<(Real, Vec<Real>)>,
}

impl ChainTow {
    /// Segments per chain.
    pub fn segments(&self) -> usize {
        self.stations - 1
    }

    /// Node index of station `k` of chain `c`.
    pub fn node(&self, c: usize, k: usize) -> usize {
        c * self.stations + k
    }

    /// Position of node `i`.
    pub fn position(&self, i: usize) -> V3 {
        [self.x[0][i], self.x[1][i], self.x[2][i]]
    }

    /// Put together a tow from its nodes (chain by chain, `stations` each,
    /// the first and last of each fixed); velocities and forces zero.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        chains: usize,
        stations: usize,
        x: [Vec<Real>; 3],
        mass: Vec<Real>,
        radius: Vec<Real>,
        rest_length: Vec<Real>,
        law: ChainLaw,
        skin: Real,
    ) -> Self {
        let n = chains * stations;
        assert!(stations >= 2 && x.iter().all(|c| c.len() == n) && mass.len() == n);
        assert_eq!(radius.len(), chains);
        assert_eq!(rest_length.len(), stations - 1);
        let reference_length: Real = rest_length.iter().sum();
        let rest_fraction = rest_length.iter().map(|l| l / reference_length).collect();
        let fixed: Vec<bool> = (0..n)
            .map(|i| i % stations == 0 || i % stations == stations - 1)
            .collect();
        let inv_mass = mass
            .iter()
            .zip(&fixed)
            .map(|(&m, &f)| if f { 0.0 } else { 1.0 / m })
            .collect();
        let mut tow = Self {
            chains,
            stations,
            v: std::array::from_fn(|_| vec![0.0; n]),
            f: std::array::from_fn(|_| vec![0.0; n]),
            x,
            mass,
            inv_mass,
            fixed,
            radius,
            filament: (0..chains).collect(),
            rest_length,
            rest_fraction,
            loads: Vec::new(),
            law,
            natural_length: reference_length,
            tension: vec![0.0; chains * (stations - 1)],
            bar_force: vec![[0.0; 3]; chains * (stations - 1)],
            bar_stretch: Vec::new(),
            contact_history: ContactHistory::default(),
            slide_work: 0.0,
            time_step: 0.0,
            list: SegmentList::new(skin),
            chunks: parallel::chunks_for(n),
            mass_scale: None,
            mass_metric_mixing: true,
            chain_chunks: {
                // Chunks of about 2500 nodes (fixed by the tow, not by the
                // threads): a chunk's buffer spans its chains and the
                // neighbours its pairs reach.
                let count = (n / 2500).clamp(1, parallel::MAX_CHUNKS.min(chains));
                (0..count)
                    .map(|k| k * chains / count..(k + 1) * chains / count)
                    .collect()
            },
            scratch: Mutex::new(Vec::new()),
            saved_dissipation: None,
            saved_stiffness: None,
            watch_z: 0.0,
        };
        if let Some(zone) = tow.law.contact_zone {
            // Stations by the first chain's segment midpoints as built.
            let inside: Vec<usize> = (0..stations - 1)
                .filter(|&k| (0.5 * (tow.x[2][k] + tow.x[2][k + 1])).abs() < zone)
                .collect();
            tow.list.window = Some(match (inside.first(), inside.last()) {
                (Some(&lo), Some(&hi)) => lo..hi + 1,
                _ => 0..0,
            });
        }
        tow.rebuild();
        tow
    }

    /// Hold node `i` in place (`true`) or let it move.
    pub fn set_fixed(&mut self, i: usize, fixed: bool) {
        self.fixed[i] = fixed;
        self.inv_mass[i] = if fixed { 0.0 } else { 1.0 / self.mass[i] };
    }

    /// Scale the node masses for relaxation (docs/chains.md §2.3):
    /// m_j = K_j τ², with K_j an upper estimate of node j's stiffness, so
    /// that every node's highest frequency is about 1/τ and one time step
    /// of the order of τ suits them all. K_j adds its segments' axial
    /// stiffness, its hinges', the capsule contacts its segments have in
    /// the neighbour list (at most six) and the bar where its segments are
    /// within reach of it. The masses follow the contacts: they are
    /// scaled again at every rebuild of the list. Only the static state is
    /// physical: the masses change the path, not the equilibrium.
    pub fn scale_masses(&mut self, tau: Real) {
        self.mass_scale = Some(tau);
        self.rescale_masses();
    }

    /// [`ChainTow::scale_masses`] with the τ set, for the current list.
    fn rescale_masses(&mut self) {
        let Some(tau) = self.mass_scale else {
            return;
        };
        let segments = self.segments();
        let mut pairs = vec![0u32; self.chains * segments];
        for &(a, b) in &self.list.pairs {
            pairs[a as usize] += 1;
            pairs[b as usize] += 1;
        }
        let bars = &self.law.bars;
        // The stiffness of the bars within reach of a point.
        let near_bars = |p: V3, a: Real| -> Real {
            bars.iter()
                .filter(|b| b.reach_of(p) < b.radius + a + self.list.skin + 4.0 * a)
                .map(|b| b.stiffness)
                .sum()
        };
        for c in 0..self.chains {
            for k in 0..self.stations {
                let mut stiffness = 0.0;
                for s in [k.wrapping_sub(1), k] {
                    if s >= segments {
                        continue;
                    }
                    let l = self.rest_length[s];
                    stiffness += match &self.law.axial {
                        Axial::Constant { tension } => tension[c] / l,
                        // The tension's lateral stiffness T/l (the whole
                        // chain's c_i is negligible per node).
                        Axial::Strain { load, .. } => load / self.chains as Real / l,
                        Axial::Elastic { stiffness, .. } => stiffness[c] / self.rest_fraction[s],
                    };
                    stiffness += self.law.spacing / self.rest_fraction[s];
                    stiffness += 16.0 * self.law.bending[c] / l.powi(3);
                    // A segment pairs with up to three of a neighbour
                    // chain's; about one of them faces each point.
                    let neighbours = (pairs[c * segments + s] as Real / 2.0).clamp(0.0, 6.0);
                    stiffness += 0.5 * l * neighbours * self.law.contact_stiffness;
                    let i = self.node(c, s);
                    let (p0, p1) = (self.position(i), self.position(i + 1));
                    let a = self.radius[c];
                    stiffness += 0.5 * l * near_bars(p0, a).max(near_bars(p1, a));
                }
                let i = self.node(c, k);
                self.mass[i] = stiffness * tau * tau;
                self.inv_mass[i] = if self.fixed[i] {
                    0.0
                } else {
                    1.0 / self.mass[i]
                };
            }
        }
    }

    /// Rebuild the neighbour list now (and scale the masses to it).
    pub fn rebuild(&mut self) {
        self.list
            .build(&self.x, self.chains, self.stations, &self.radius);
        self.rescale_masses();
        self.follow_list_with_history();
    }

    /// With capsule friction, the stretches keyed for the current list
    /// (carried over from the last keys); without, none.
    fn follow_list_with_history(&mut self) {
        if self.law.contact_friction.is_none() {
            if !self.contact_history.stretch.is_empty() {
                self.contact_history = ContactHistory::default();
            }
        } else if self.contact_history.built_for != self.list.rebuilds {
            self.contact_history = ContactHistory::build(
                &self.list.faces,
                self.chains,
                self.law.quadrature,
                &self.contact_history,
                self.list.rebuilds,
            );
        }
    }

    /// The length of segment k of chain c, m.
    pub fn segment_length(&self, c: usize, k: usize) -> Real {
        let i = self.node(c, k);
        let d = sub(self.position(i + 1), self.position(i));
        dot(d, d).sqrt()
    }

    /// The length of chain c from clamp to clamp, m.
    pub fn chain_length(&self, c: usize) -> Real {
        (0..self.segments())
            .map(|k| self.segment_length(c, k))
            .sum()
    }

    /// Solve the natural length ℓ at which the chains carry the load
    /// (docs/chains.md §2.1) exactly: Σ c_i (L − w ℓ)₊ over the chains
    /// ([`Axial::Strain`], w = 1) or segments ([`Axial::Elastic`]) equals
    /// the load. With s = L/w − L_0 and c' = c w this is the 2D strain
    /// model's Σ c' max(0, s + ΔL) = load, ΔL = L_0 − ℓ, solved by
    /// [`crate::force::tension::solve_extension`] from the last ℓ.
    fn solve_natural_length(&mut self) {
        let l0: Real = self.rest_length.iter().sum();
        let (load, terms): (Real, Vec<(Real, Real)>) = match &self.law.axial {
            Axial::Strain { stiffness, load } => (
                *load,
                (0..self.chains)
                    .map(|c| (self.chain_length(c) - l0, stiffness[c]))
                    .collect(),
            ),
            Axial::Elastic {
                stiffness,
                load: Some(load),
            } => (
                *load,
                (0..self.chains)
                    .flat_map(|c| (0..self.segments()).map(move |k| (c, k)))
                    .map(|(c, k)| {
                        let w = self.rest_fraction[k];
                        (self.segment_length(c, k) / w - l0, stiffness[c] * w)
                    })
                    .collect(),
            ),
            _ => return,
        };
        let (s, c): (Vec<Real>, Vec<Real>) = terms.into_iter().unzip();
        let extension =
            crate::force::tension::solve_extension(&s, &c, load, l0 - self.natural_length);
        self.natural_length = l0 - extension;
    }

    /// Every force of the current state into `out` (overwritten), with the
    /// natural length ℓ as it is; returns the energies (zero unless
    /// `energy`).
    fn evaluate(&self, out: &mut Evaluation, energy: bool) -> Energy {
        let n = self.mass.len();
        let segments = self.segments();
        let mut parts = std::mem::take(&mut *lock(&self.scratch));
        parts.resize_with(self.chain_chunks.len(), Default::default);
        // Each chunk of chains: its chains' tension, bending and bar, and
        // the contacts of the faces it owns (the faces whose lower chain
        // is one of its chains), into a buffer of its own; the buffers are
        // then added up in chunk order (the same bits on any number of
        // threads).
        let faces = &self.list.faces;
        let starts: Vec<usize> = self
            .chain_chunks
            .iter()
            .map(|r| faces.partition_point(|f| (f.owner as usize) < r.start))
            .chain(std::iter::once(faces.len()))
            .collect();
        // A chunk's buffer covers its chains and the higher ones its faces
        // reach (a face's owner is its lower chain).
        let spans: Vec<Range<usize>> = (0..self.chain_chunks.len())
            .map(|k| {
                let chains = &self.chain_chunks[k];
                let reach = faces[starts[k]..starts[k + 1]]
                    .iter()
                    .map(|f| f.chain.max(f.other) as usize + 1)
                    .max()
                    .unwrap_or(chains.end)
                    .max(chains.end);
                chains.start * self.stations..reach * self.stations
            })
            .collect();
        let points = self.law.quadrature;
        let drift = search::drift(&self.x, self.list.reference());
        // A chunk's own segments and bar-friction points.
        let owned = |k: usize| {
            let chains = &self.chain_chunks[k];
            chains.start * segments..chains.end * segments
        };
        // A point's friction stretch on every bar.
        let slots = points * self.law.bars.len();
        let owned_points = |k: usize| {
            let segments = owned(k);
            segments.start * slots..segments.end * slots
        };
        let owned_slots = |k: usize| self.contact_history.slots(self.chain_chunks[k].clone());
        let energies = parallel::map_items(parts.iter_mut().enumerate(), |(k, part)| {
            let span = spans[k].clone();
            part.reset(span.start, span.len(), owned(k));
            part.start_stretch(&self.bar_stretch, owned_points(k));
            part.start_contact_stretch(owned_slots(k));
            let chains = self.chain_chunks[k].clone();
            let mut e = Energy::default();
            self.axial(part, energy, &mut e, chains.clone());
            self.bending(part, energy, &mut e, chains.clone());
            self.bar(part, energy, &mut e, chains);
            self.contacts(part, energy, &mut e, starts[k]..starts[k + 1], drift);
            e
        });
        // Every segment and point is some chunk's own: the output's are
        // copied from the chunks, not started from the last state.
        out.reset(0, n, 0..self.chains * segments);
        out.bar_stretch.clear();
        out.bar_stretch.resize(self.bar_stretch.len(), [0.0; 2]);
        out.contact_stretch.clear();
        out.contact_stretch
            .resize(self.contact_history.stretch.len(), [0.0; 3]);
        for (k, part) in parts.iter().enumerate() {
            if !self.bar_stretch.is_empty() {
                out.bar_stretch[owned_points(k)].copy_from_slice(&part.bar_stretch);
            }
            out.contact_stretch[owned_slots(k)].copy_from_slice(&part.contact_stretch);
            let span = spans[k].clone();
            for c in 0..3 {
                for (o, p) in out.f[c][span.clone()].iter_mut().zip(&part.f[c]) {
                    *o += p;
                }
            }
            out.tension[owned(k)].copy_from_slice(&part.tension);
            out.bar_force[owned(k)].copy_from_slice(&part.bar_force);
        }
        *lock(&self.scratch) = parts;
        let mut e = energies.iter().fold(Energy::default(), |a, b| Energy {
            springs: a.springs + b.springs,
            tension: a.tension + b.tension,
            loads: a.loads + b.loads,
            slide_work: a.slide_work + b.slide_work,
        });
        if energy {
            match &self.law.axial {
                Axial::Strain { load, .. }
                | Axial::Elastic {
                    load: Some(load), ..
                } => {
                    e.tension += load * self.natural_length;
                }
                _ => {}
            }
        }
        let damping = &self.law.virtual_damping;
        for i in 0..n {
            for c in 0..3 {
                out.f[c][i] -= damping[i] * self.v[c][i];
            }
        }
        for &(i, load) in &self.loads {
            for c in 0..3 {
                out.f[c][i] += load[c];
            }
            if energy {
                e.loads -= dot(load, self.position(i));
            }
        }
        for i in 0..n {
            if self.fixed[i] {
                for c in 0..3 {
                    out.f[c][i] = 0.0;
                }
            }
        }
        e
    }

    /// Tension along every segment: the law's, plus the node spacing's
    /// κ (l_s / w_s − L_c) (docs/chains.md §2.1).
    fn axial(&self, out: &mut Evaluation, energy: bool, e: &mut Energy, chains: Range<usize>) {
        let segments = self.segments();
        let kappa = self.law.spacing;
        // Each segment's axis and length, measured once per chain.
        let mut axes: Vec<(V3, Real)> = Vec::with_capacity(segments);
        for c in chains {
            axes.clear();
            axes.extend((0..segments).map(|k| {
                let i = self.node(c, k);
                let d = sub(self.position(i + 1), self.position(i));
                (d, dot(d, d).sqrt())
            }));
            let length: Real = axes.iter().map(|a| a.1).sum();
            let chain_tension = match &self.law.axial {
                Axial::Strain { stiffness, .. } => {
                    let stretch = (length - self.natural_length).max(0.0);
                    if energy {
                        e.springs += 0.5 * stiffness[c] * stretch * stretch;
                    }
                    stiffness[c] * stretch
                }
                _ => 0.0,
            };
            for (k, &(d, l)) in axes.iter().enumerate() {
                let i = self.node(c, k);
                let w = self.rest_fraction[k];
                let mut t = match &self.law.axial {
                    Axial::Constant { tension } => {
                        if energy {
                            e.tension += tension[c] * l;
                        }
                        tension[c]
                    }
                    Axial::Strain { .. } => chain_tension,
                    Axial::Elastic { stiffness, .. } => {
                        let stretch = (l - w * self.natural_length).max(0.0);
                        if energy {
                            e.springs += 0.5 * stiffness[c] / w * stretch * stretch;
                        }
                        stiffness[c] / w * stretch
                    }
                };
                if kappa != 0.0 {
                    let uneven = l / w - length;
                    if energy {
                        e.springs += 0.5 * kappa * w * uneven * uneven;
                    }
                    t += kappa * uneven;
                }
                out.tension[c * segments + k - out.first_segment] = t;
                let u = d.map(|x| x / l);
                out.add(i, t, u);
                out.add(i + 1, -t, u);
            }
        }
    }

    /// Bending at every inner node: E = (B / l̄)(1 − û₁·û₂) with l̄ the
    /// mean rest length of the two segments (docs/chains.md §2.2), ½ B κ²
    /// l̄ for small angles.
    fn bending(&self, out: &mut Evaluation, energy: bool, e: &mut Energy, chains: Range<usize>) {
        let segments = self.segments();
        for c in chains {
            let b = self.law.bending[c];
            if b == 0.0 {
                continue;
            }
            for k in 1..segments {
                let i = self.node(c, k);
                let e1 = sub(self.position(i), self.position(i - 1));
                let e2 = sub(self.position(i + 1), self.position(i));
                let (l1, l2) = (dot(e1, e1).sqrt(), dot(e2, e2).sqrt());
                let kb = 2.0 * b / (self.rest_length[k - 1] + self.rest_length[k]);
                let u1 = e1.map(|x| x / l1);
                let u2 = e2.map(|x| x / l2);
                let cos = dot(u1, u2);
                if energy {
                    e.springs += kb * (1.0 - cos);
                }
                let g1: V3 = std::array::from_fn(|a| (u2[a] - cos * u1[a]) / l1);
                let g2: V3 = std::array::from_fn(|a| (u1[a] - cos * u2[a]) / l2);
                out.add(i - 1, -kb, g1);
                out.add(i, kb, sub(g1, g2));
                out.add(i + 1, kb, g2);
            }
        }
    }

    /// The velocity of the point at `s` along the segment from node `i`.
    #[inline(always)]
    fn velocity_at(&self, i: usize, s: Real) -> V3 {
        std::array::from_fn(|c| (1.0 - s) * self.v[c][i] + s * self.v[c][i + 1])
    }

    /// Every touching quadrature point of the list's faces `faces`
    /// (indices into the list), in list order: each point of a face's
    /// segment against its nearest segment of the face's chain, which it
    /// finds from the segment of its own station, walking to the
    /// neighbouring station where that is nearer ([`meet`]); half the
    /// weight, as the other chain's points count against this one too
    /// (docs/chains.md §3).
    ///
    /// A face whose segments' centre lines were farther apart at the
    /// list's build than the contact distance plus twice the `drift` (the
    /// farthest any node has moved since) cannot touch, and is skipped.
    #[inline(always)]
    fn for_each_touching(&self, faces: Range<usize>, drift: Real, mut each: impl FnMut(&Touching)) {
        let segments = self.segments();
        let m = self.law.quadrature;
        // The stations whose segments take contacts: a segment's neighbour
        // outside them is no competitor for a point (`meet`).
        let window = self.list.window.clone().unwrap_or(0..segments);
        let window = window.start..window.end.min(segments);
        let segment_of = |cb: usize, kb: usize| {
            let i = self.node(cb, kb);
            ChainSegment::new(
                (kb > window.start).then(|| self.position(i - 1)),
                self.position(i),
                self.position(i + 1),
                (kb + 1 < window.end).then(|| self.position(i + 2)),
            )
        };
        // The points' places along a segment, and their share of it.
        let share = 0.5 / m as Real;
        let places: Vec<Real> = (0..m).map(|j| (j as Real + 0.5) / m as Real).collect();
        for face in faces {
            let f = self.list.faces[face];
            let (ca, ka, cb) = (f.chain as usize, f.station as usize, f.other as usize);
            let reach = self.radius[ca] + self.radius[cb];
            if self.list.gaps[face] - 2.0 * drift >= reach {
                continue;
            }
            let ia = self.node(ca, ka);
            let (a0, a1) = (self.position(ia), self.position(ia + 1));
            let axis = sub(a1, a0);
            let weight = share * self.rest_length[ka];
            // The other chain's segments at stations ka − 1, ka, ka + 1
            // (those in the window), made when a point first needs them.
            let (lo, hi) = (ka.saturating_sub(1).max(window.start), ka + 1 < window.end);
            let mut near: [Option<ChainSegment>; 3] = [None; 3];
            for (j, &s) in places.iter().enumerate() {
                let p = add_scaled(a0, s, axis);
                let mut kb = ka;
                let mut found = None;
                // Each step moves one station; the rule never sends a point
                // back, so two steps reach either end.
                for _ in 0..3 {
                    let segment = near[kb + 1 - ka].get_or_insert_with(|| segment_of(cb, kb));
                    match meet(p, s, segment, reach) {
                        Meet::Touch(point) => {
                            found = Some(point);
                            break;
                        }
                        Meet::Previous if kb == ka && ka > lo => kb -= 1,
                        Meet::Next if kb == ka && hi => kb += 1,
                        _ => break,
                    }
                }
                let Some(point) = found else {
                    continue;
                };
                each(&Touching {
                    face,
                    station: j,
                    first: ia,
                    second: self.node(cb, kb),
                    weight,
                    radius: self.radius[ca],
                    point,
                });
            }
        }
    }

    /// The line contacts of the list's faces `faces` (indices into the
    /// list) at their touching points ([`Self::for_each_touching`]), with
    /// their friction (docs/friction.md, "Friction in the chain model")
    /// and cohesion (docs/chains.md §3.2).
    fn contacts(
        &self,
        out: &mut Evaluation,
        energy: bool,
        e: &mut Energy,
        faces: Range<usize>,
        drift: Real,
    ) {
        let m = self.law.quadrature;
        let (k, gamma) = (self.law.contact_stiffness, self.law.contact_damping);
        let pull = self.law.cohesion.map_or(0.0, |c| c.attraction());
        let friction = self.law.contact_friction;
        let history = &self.contact_history;
        self.for_each_touching(faces, drift, |t| {
            let (first, second, w, lp) = (t.first, t.second, t.weight, &t.point);
            let s = lp.s;
            let dv = (gamma != 0.0 || friction.is_some())
                .then(|| sub(self.velocity_at(first, s), self.velocity_at(second, lp.t)));
            // The dashpot only where there is one (a static relaxer
            // switches it off).
            let approach = match dv {
                Some(dv) if gamma != 0.0 => -dot(dv, lp.n),
                _ => 0.0,
            };
            // The repulsion caps the friction; the cohesion pulls the
            // capsules together beside it (docs/model.md §4.9).
            let repulsion = w * (k * lp.overlap + gamma * approach);
            let f = repulsion - w * pull;
            if energy {
                e.springs += w * 0.5 * k * lp.overlap * lp.overlap;
                if pull != 0.0 {
                    e.springs -= w * pull * lp.overlap;
                }
            }
            let (Some(law), Some(dv)) = (&friction, dv) else {
                out.add(first, (1.0 - s) * f, lp.n);
                out.add(first + 1, s * f, lp.n);
                out.add(second, -(1.0 - lp.t) * f, lp.n);
                out.add(second + 1, -lp.t * f, lp.n);
                return;
            };
            let slot = t.face * m + t.station;
            let point = law.weighted(w);
            let (xi, ft) = friction::slide(
                &point,
                history.stretch[slot],
                lp.n,
                dv,
                self.time_step,
                repulsion.max(0.0),
            );
            if energy {
                e.springs += 0.5 * point.stiffness * dot(xi, xi);
            }
            out.contact_stretch[slot - out.first_slot] = xi;
            let force: V3 = std::array::from_fn(|a| lp.n[a] * f + ft[a]);
            out.add(first, 1.0 - s, force);
            out.add(first + 1, s, force);
            out.add(second, -(1.0 - lp.t), force);
            out.add(second + 1, -lp.t, force);
        });
    }

    /// The bars' push on every segment's quadrature points (each point's
    /// friction stretch on bar b at slot point · bars + b).
    fn bar(&self, out: &mut Evaluation, energy: bool, e: &mut Energy, chains: Range<usize>) {
        let bars = &self.law.bars;
        if bars.is_empty() {
            return;
        }
        let segments = self.segments();
        let m = self.law.quadrature;
        let nb = bars.len();
        for c in chains {
            for k in 0..segments {
                let i = self.node(c, k);
                let (p0, p1) = (self.position(i), self.position(i + 1));
                let mut total = [0.0; 3];
                for (b, bar) in bars.iter().enumerate() {
                    let first = out.first_point;
                    let slot = |j: usize| ((c * segments + k) * m + j) * nb + b - first;
                    // No point of a segment wholly beyond z = z_b ± (R + a)
                    // reaches the bar.
                    let reach_z = bar.radius + self.radius[c];
                    let (z0, z1) = (p0[2] - bar.axis[1], p1[2] - bar.axis[1]);
                    if z0.min(z1) > reach_z || z0.max(z1) < -reach_z {
                        if bar.friction.is_some() {
                            for j in 0..m {
                                out.bar_stretch[slot(j)] = [0.0; 2];
                            }
                        }
                        continue;
                    }
                    let w = self.rest_length[k] / m as Real;
                    for j in 0..m {
                        let s = (j as Real + 0.5) / m as Real;
                        let Some((n, overlap)) =
                            bar_point(p0, p1, s, self.radius[c], bar.axis, bar.radius)
                        else {
                            if bar.friction.is_some() {
                                out.bar_stretch[slot(j)] = [0.0; 2];
                            }
                            continue;
                        };
                        let v = self.velocity_at(i, s);
                        let approach = -dot(v, n);
                        let f = w * (bar.stiffness * overlap + bar.damping * approach);
                        if energy {
                            e.springs += w * 0.5 * bar.stiffness * overlap * overlap;
                        }
                        out.add(i, (1.0 - s) * f, n);
                        out.add(i + 1, s * f, n);
                        for a in 0..3 {
                            total[a] += f * n[a];
                        }
                        if let Some(law) = &bar.friction {
                            // Cundall–Strack in the tangent plane (x̂, t̂),
                            // t̂ = ±(0, n_z, −n_y) round the bar, the way
                            // its surface turns under a tow sliding to +z;
                            // per unit length times the point's weight.
                            let turn = bar.side.sign();
                            let t = [0.0, turn * n[2], -turn * n[1]];
                            let speed = [v[0], dot(v, t) - bar.slide_speed];
                            let moved = speed.map(|u| u * self.time_step);
                            let point = law.weighted(w);
                            let xi = &mut out.bar_stretch[slot(j)];
                            let (ft, _) = point.force_vec(xi, &moved, &speed, f.max(0.0));
                            if energy {
                                e.springs +=
                                    0.5 * point.stiffness * (xi[0] * xi[0] + xi[1] * xi[1]);
                            }
                            e.slide_work += ft[1] * bar.slide_speed * self.time_step;
                            let force = [ft[0], ft[1] * t[1], ft[1] * t[2]];
                            out.add(i, 1.0 - s, force);
                            out.add(i + 1, s, force);
                            for a in 0..3 {
                                total[a] += force[a];
                            }
                        }
                    }
                }
                out.bar_force[c * segments + k - out.first_segment] = total;
            }
        }
    }

    /// Where chain `c` crosses the plane z = `z`: (x, y), interpolated
    /// along the segment that crosses it (None if none does).
    pub fn crossing(&self, c: usize, z: Real) -> Option<(Real, Real)> {
        self.crossing_segment(c, z).map(|(_, x, y)| (x, y))
    }

    /// [`ChainTow::crossing`] with the index of the crossing segment.
    pub fn crossing_segment(&self, c: usize, z: Real) -> Option<(usize, Real, Real)> {
        (0..self.segments()).find_map(|k| {
            let i = self.node(c, k);
            let (z0, z1) = (self.x[2][i], self.x[2][i + 1]);
            if (z0 <= z && z < z1) || (z1 <= z && z < z0) {
                let s = (z - z0) / (z1 - z0);
                Some((
                    k,
                    self.x[0][i] + s * (self.x[0][i + 1] - self.x[0][i]),
                    self.x[1][i] + s * (self.x[1][i + 1] - self.x[1][i]),
                ))
            } else {
                None
            }
        })
    }

    /// The tow's spread at z: max(x + a) − min(x − a) over the chains
    /// crossing that plane (docs/model.md §7.1 in the cross-section), m.
    pub fn spread_at(&self, z: Real) -> Real {
        width(
            (0..self.chains).filter_map(|c| self.crossing(c, z).map(|(x, _)| (x, self.radius[c]))),
        )
    }
}

/// The width max(u + a) − min(u − a) of disks at positions u with radii
/// a, given as (u, a); 0 for none.
pub(crate) fn width(disks: impl Iterator<Item = (Real, Real)>) -> Real {
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    for (u, a) in disks {
        lo = lo.min(u - a);
        hi = hi.max(u + a);
    }
    if hi >= lo { hi - lo } else { 0.0 }
}

/// The outputs of one force evaluation (of one chunk: forces on the
/// nodes from `offset` on).
#[derive(Clone, Debug, Default)]
struct Evaluation {
    /// The first node of `f`.
    offset: usize,
    f: [Vec<Real>; 3],
    tension: Vec<Real>,
    bar_force: Vec<V3>,
    /// The bar friction's stretches after this evaluation, of the points
    /// from `first_point` on.
    bar_stretch: Vec<[Real; 2]>,
    /// The first segment of `tension` and `bar_force`.
    first_segment: usize,
    /// The first bar-friction point of `bar_stretch`.
    first_point: usize,
    /// The capsule friction's stretches after this evaluation, of the
    /// slots from `first_slot` on (zero where a point touches nothing).
    contact_stretch: Vec<V3>,
    /// The first slot of `contact_stretch`.
    first_slot: usize,
}

impl Evaluation {
    /// Zero forces for `nodes` nodes from `offset`, and tensions and bar
    /// forces for the segments `segments`.
    fn reset(&mut self, offset: usize, nodes: usize, segments: Range<usize>) {
        self.offset = offset;
        for c in &mut self.f {
            c.clear();
            c.resize(nodes, 0.0);
        }
        self.first_segment = segments.start;
        self.tension.clear();
        self.tension.resize(segments.len(), 0.0);
        self.bar_force.clear();
        self.bar_force.resize(segments.len(), [0.0; 3]);
    }

    /// Start the stretches of the points `points` from `stretch` (none
    /// without bar friction, when `stretch` is empty).
    fn start_stretch(&mut self, stretch: &[[Real; 2]], points: Range<usize>) {
        self.bar_stretch.clear();
        if !stretch.is_empty() {
            self.first_point = points.start;
            self.bar_stretch.extend_from_slice(&stretch[points]);
        }
    }

    /// Start the capsule friction's stretches of `slots` at zero: a point
    /// that touches nothing in this evaluation keeps none.
    fn start_contact_stretch(&mut self, slots: Range<usize>) {
        self.first_slot = slots.start;
        self.contact_stretch.clear();
        self.contact_stretch.resize(slots.len(), [0.0; 3]);
    }

    /// Add `force` × `weight` to node `i`.
    #[inline(always)]
    fn add(&mut self, i: usize, weight: Real, force: V3) {
        let i = i - self.offset;
        for c in 0..3 {
            self.f[c][i] += weight * force[c];
        }
    }
}

/// The potential energy of a state by term, J, and the sliding bar's
/// work over the step.
#[derive(Clone, Copy, Debug, Default)]
struct Energy {
    /// Elastic springs: contacts, bar, axial strain, bending.
    springs: Real,
    /// The tension's potential: Σ T_i L_i (constant) or W ℓ (strain).
    tension: Real,
    /// The external loads' potential, −F·x.
    loads: Real,
    /// The work the sliding bar's surface did on its friction springs
    /// over the step that led here (its force times V Δt), J; always
    /// added up, whether or not the energy is asked for.
    slide_work: Real,
}

impl Model<3> for ChainTow {
    type WatchMemory = ();

    fn len(&self) -> usize {
        self.mass.len()
    }

    fn id(&self, i: usize) -> u32 {
        i as u32
    }

    fn dofs(&mut self) -> Dofs<'_, 3> {
        let [x0, x1, x2] = &mut self.x;
        let [v0, v1, v2] = &mut self.v;
        let [f0, f1, f2] = &mut self.f;
        Dofs {
            x: [x0, x1, x2],
            v: [v0, v1, v2],
            f: [f0, f1, f2],
            mass: &self.mass,
            inv_mass: &self.inv_mass,
            chunks: &self.chunks,
            reference: self.list.reference(),
            spatial: 3,
            rebuild_limit2: self.list.displacement_limit2(),
        }
    }

    fn rebuild_neighbours(&mut self) {
        self.rebuild();
    }

    fn update_neighbours(&mut self) {
        if self.list.needs_rebuild(&self.x) {
            self.rebuild();
        }
    }

    fn forces_then<F: Finish<3>>(&mut self, with_energy: bool, finish: F) -> (Real, Acc) {
        self.solve_natural_length();
        let mut out = Evaluation {
            offset: 0,
            f: std::mem::take(&mut self.f),
            tension: std::mem::take(&mut self.tension),
            bar_force: std::mem::take(&mut self.bar_force),
            ..Evaluation::default()
        };
        let friction = self.law.bars.iter().any(|b| b.friction.is_some());
        let slots = self.chains * self.segments() * self.law.quadrature * self.law.bars.len();
        if friction && self.bar_stretch.len() != slots {
            self.bar_stretch = vec![[0.0; 2]; slots];
        }
        self.follow_list_with_history();
        let e = self.evaluate(&mut out, with_energy);
        self.slide_work += e.slide_work;
        (self.f, self.tension, self.bar_force) = (out.f, out.tension, out.bar_force);
        if friction {
            self.bar_stretch = out.bar_stretch;
        }
        if self.law.contact_friction.is_some() {
            self.contact_history.stretch = out.contact_stretch;
        }
        let mut acc = [0.0; 4];
        for chunk in &self.chunks {
            let mut part = [0.0; 4];
            for i in chunk.start..chunk.end {
                let force = [self.f[0][i], self.f[1][i], self.f[2][i]];
                let mut v = [self.v[0][i], self.v[1][i], self.v[2][i]];
                let done = finish(&force, &mut v, self.inv_mass[i], self.mass[i]);
                for c in 0..3 {
                    self.v[c][i] = v[c];
                }
                part = parallel::combine(part, done);
            }
            acc = parallel::combine(acc, part);
        }
        (e.springs + e.tension + e.loads, acc)
    }

    fn refresh(&mut self) -> Real {
        if self.law.cohesion.is_none() {
            return 0.0;
        }
        let push = self.core_push();
        self.law.cohesion.as_mut().map_or(0.0, |c| c.refresh(push))
    }

    fn set_time_step(&mut self, dt: Real) {
        self.time_step = dt;
    }

    fn set_dissipation(&mut self, on: bool) {
        let law = &mut self.law;
        if on {
            if let Some(saved) = self.saved_dissipation.take() {
                (law.contact_damping, law.contact_friction) = saved.contact;
                for (b, d) in law.bars.iter_mut().zip(saved.bars) {
                    (b.damping, b.friction) = d;
                }
                law.virtual_damping = saved.virtual_damping;
            }
        } else if self.saved_dissipation.is_none() {
            let undamped = |f: &mut Option<CundallStrack>| {
                let saved = *f;
                if let Some(f) = f {
                    f.damping = 0.0;
                }
                saved
            };
            let zeros = vec![0.0; law.virtual_damping.len()];
            self.saved_dissipation = Some(SavedDissipation {
                contact: (
                    std::mem::replace(&mut law.contact_damping, 0.0),
                    undamped(&mut law.contact_friction),
                ),
                bars: law
                    .bars
                    .iter_mut()
                    .map(|b| {
                        (
                            std::mem::replace(&mut b.damping, 0.0),
                            undamped(&mut b.friction),
                        )
                    })
                    .collect(),
                virtual_damping: std::mem::replace(&mut law.virtual_damping, zeros),
            });
        }
    }

    /// One stage: a softer first stage is not implemented for the chains.
    fn allows_soft_start(&self) -> bool {
        false
    }

    /// The scaled masses follow each node's stiffness (docs/chains.md
    /// §2.3) and span four orders of magnitude.
    fn mixes_in_mass_metric(&self) -> bool {
        self.mass_metric_mixing
    }

    fn soften(&mut self, factor: Real) {
        let law = &mut self.law;
        if self.saved_stiffness.is_none() {
            let bars = law.bars.iter().map(|b| b.stiffness).collect();
            self.saved_stiffness = Some((law.contact_stiffness, bars));
        }
        law.contact_stiffness /= factor;
        for b in &mut law.bars {
            b.stiffness /= factor;
        }
    }

    fn match_soft_contacts(&mut self, _factor: Real) {}

    fn harden(&mut self) {
        if let Some((contact, bars)) = self.saved_stiffness.take() {
            self.law.contact_stiffness = contact;
            for (b, k) in self.law.bars.iter_mut().zip(bars) {
                b.stiffness = k;
            }
        }
    }

    fn energy(&self, _memory: &mut ()) -> MechanicalEnergy {
        let mut out = Evaluation::default();
        let e = self.evaluate(&mut out, true);
        MechanicalEnergy {
            potential: e.springs + e.tension + e.loads,
            elastic: e.springs,
            magnitude: e.tension.abs() + e.loads.abs(),
            nonconservative_work: self.slide_work,
            reference: 0.0,
        }
    }

    /// A node beyond the guard's domain, or inside the bar by more than
    /// its radius; then two capsules overlapping by more than the guard's
    /// limit (a fraction of the sum of their radii) at a segment's middle.
    fn check(&self, iteration: u64, guard: &Guard) -> Result<(), Divergence> {
        let segments = self.segments();
        for &(sa, sb) in &self.list.pairs {
            let (sa, sb) = (sa as usize, sb as usize);
            let (ca, cb) = (sa / segments, sb / segments);
            let (ia, ib) = (self.node(ca, sa % segments), self.node(cb, sb % segments));
            let reach = self.radius[ca] + self.radius[cb];
            let lp = line_point(
                self.position(ia),
                self.position(ia + 1),
                self.position(ib),
                self.position(ib + 1),
                0.5,
                reach,
            );
            if let Some(lp) = lp
                && lp.overlap > guard.overlap_limit * reach
            {
                return Err(Divergence {
                    iteration,
                    quantity: format!(
                        "chains {ca} and {cb} overlap by {:.3} of their radii's sum at station {}",
                        lp.overlap / reach,
                        sa % segments
                    ),
                    hint: "contacts are too soft for the load or the time step too large: raise the contact stiffness (lower the target overlap) or shorten the step".into(),
                });
            }
        }
        for i in 0..self.mass.len() {
            let p = self.position(i);
            let far = p.iter().any(|c| c.abs() > guard.domain);
            let a = self.radius[i / self.stations];
            let inside = self.law.bars.iter().any(|b| b.reach_of(p) < b.radius - a);
            if far || inside {
                return Err(Divergence {
                    iteration,
                    quantity: format!(
                        "node {i} (chain {}, station {}) left the domain at ({:.4e}, {:.4e}, {:.4e}) m",
                        i / self.stations,
                        i % self.stations,
                        p[0],
                        p[1],
                        p[2]
                    ),
                    hint: crate::solver::HINT_TIME_STEP.into(),
                });
            }
        }
        Ok(())
    }

    /// The spread at the main bar's apex ([`ChainTow::watch_z`]).
    fn observable(&self) -> Real {
        self.spread_at(self.watch_z)
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Clone for ChainTow {
    fn clone(&self) -> Self {
        Self {
            chains: self.chains,
            stations: self.stations,
            x: self.x.clone(),
            v: self.v.clone(),
            f: self.f.clone(),
            mass: self.mass.clone(),
            inv_mass: self.inv_mass.clone(),
            fixed: self.fixed.clone(),
            radius: self.radius.clone(),
            filament: self.filament.clone(),
            rest_length: self.rest_length.clone(),
            rest_fraction: self.rest_fraction.clone(),
            loads: self.loads.clone(),
            law: self.law.clone(),
            natural_length: self.natural_length,
            tension: self.tension.clone(),
            bar_force: self.bar_force.clone(),
            bar_stretch: self.bar_stretch.clone(),
            contact_history: self.contact_history.clone(),
            slide_work: self.slide_work,
            time_step: self.time_step,
            list: self.list.clone(),
            chunks: self.chunks.clone(),
            chain_chunks: self.chain_chunks.clone(),
            scratch: Mutex::new(Vec::new()),
            mass_scale: self.mass_scale,
            mass_metric_mixing: self.mass_metric_mixing,
            watch_z: self.watch_z,
            saved_dissipation: self.saved_dissipation.clone(),
            saved_stiffness: self.saved_stiffness.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::capsule::chain_point;
    use super::*;

    /// A T300 tow of `chains` chains over R = 3 mm from its bundle, after
    /// `steps` damped steps (the chains pressed into each other as they
    /// spread).
    fn spreading(chains: usize, steps: usize, window: Option<Real>) -> ChainTow {
        let (mut tow, stepper) = crate::bench::bundle_over_bar(chains, window);
        for _ in 0..steps {
            stepper.step::<_, 3>(&mut tow);
        }
        tow
    }

    /// Every touching point, as (point segment, point, other chain's
    /// node, overlap), sorted.
    type Points = Vec<(usize, usize, usize, Real)>;

    /// The touching points of every listed pair, both ways, each point
    /// tried against the pair's other segment alone (the rule of
    /// `chain_point`, segment by segment).
    fn pair_by_pair(tow: &ChainTow) -> Points {
        let segments = tow.segments();
        let m = tow.law.quadrature;
        let window = tow.list.window.clone().unwrap_or(0..segments);
        let mut found = Vec::new();
        for &(sa, sb) in &tow.list.pairs {
            for (s1, s2) in [(sa as usize, sb as usize), (sb as usize, sa as usize)] {
                let (c1, k1, c2, k2) = (s1 / segments, s1 % segments, s2 / segments, s2 % segments);
                let (i1, i2) = (tow.node(c1, k1), tow.node(c2, k2));
                let segment = ChainSegment::new(
                    (k2 > window.start).then(|| tow.position(i2 - 1)),
                    tow.position(i2),
                    tow.position(i2 + 1),
                    (k2 + 1 < window.end).then(|| tow.position(i2 + 2)),
                );
                let reach = tow.radius[c1] + tow.radius[c2];
                for j in 0..m {
                    let s = (j as Real + 0.5) / m as Real;
                    let (p0, p1) = (tow.position(i1), tow.position(i1 + 1));
                    if let Some(lp) = chain_point(p0, p1, s, &segment, reach) {
                        found.push((s1, j, i2, lp.overlap));
                    }
                }
            }
        }
        found.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        found
    }

    fn by_faces(tow: &ChainTow) -> Points {
        let segments = tow.segments();
        let mut found = Vec::new();
        let drift = search::drift(&tow.x, tow.list.reference());
        tow.for_each_touching(0..tow.list.faces.len(), drift, |t| {
            let f = tow.list.faces[t.face];
            let sa = f.chain as usize * segments + f.station as usize;
            assert_eq!(t.first, tow.node(f.chain as usize, f.station as usize));
            found.push((sa, t.station, t.second, t.point.overlap));
        });
        found.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        found
    }

    #[test]
    fn the_faces_find_the_touching_points_of_every_listed_pair_once() {
        for window in [None, Some(2e-3)] {
            let mut tow = spreading(30, 400, window);
            // Moved since the list's build, and just rebuilt (where the
            // most faces are skipped).
            for rebuilt in [false, true] {
                if rebuilt {
                    tow.rebuild();
                }
                let drift = search::drift(&tow.x, tow.list.reference());
                assert_eq!(drift == 0.0, rebuilt);
                let expected = pair_by_pair(&tow);
                assert!(expected.len() > 1000, "{} points", expected.len());
                assert_eq!(by_faces(&tow), expected, "window {window:?}");
            }
            // Sorted, each once, with their nearest pair's distance, within
            // the list's reach.
            let (faces, gaps) = (&tow.list.faces, &tow.list.gaps);
            assert!(faces.windows(2).all(|w| w[0] < w[1]));
            let a = tow.radius[0];
            assert!(gaps.iter().all(|&g| g > 0.0 && g < 3.0 * a + tow.list.skin));
            assert!(gaps.iter().filter(|&&g| g >= 2.0 * a).count() > faces.len() / 4);
        }
    }
}
