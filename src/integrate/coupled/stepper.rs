//! The coupled model of a parameter set as a [`Stepper`]: the chain on the shared dynamic rail,
//! its bogie, a train's collectors behind it and a line's sections (docs/model.md §6–7), and the
//! per-instance constants the GPU kernel uploads.

use super::sections::{self, SectionRun};
use super::train;
use super::{
    head_static_height, BaseExcitation, CoupledCoefficients, CoupledError, CoupledState,
    ModalState, NewmarkChainConstants, StepOutput, TrailingRun, MAX_CHAIN,
};
use crate::integrate::base_motion::BaseMotion;
use crate::integrate::stepper::{self as stepping, Positions, Stepper, TrackPhase};
use crate::model::chain::ChainSpec;
use crate::model::track::Bogie;
use crate::model::BuiltModel;
use crate::params::Params;
use crate::real::Reals;
use std::sync::Arc;

/// The coupled model of a parameter set as a [`Stepper`] (f64, one instance): the chain
/// ([`ChainSpec::of`]) on the shared dynamic rail, the contact point at x_c = V t (from the
/// track phase, x / L_b, times L_b), and the bogie's ζ from the finger plates
/// ([`BaseMotion`], the dynamic bogie stepped explicitly as in the other models).
#[derive(Debug, Clone)]
pub struct CoupledStepper {
    pub(super) c: CoupledCoefficients,
    base: BaseMotion<f64>,
    /// L_b, m.
    beam_length: f64,
    /// z_n,s − z_1,s, m.
    last_offset: f64,
    /// z_i,s − z_1,s of every mass, m ([`ChainSpec::static_offset`]).
    offsets: [f64; MAX_CHAIN],
    /// The collectors behind the leading one; `None` for one collector.
    pub(super) train: Option<Train>,
    /// The line's rails; `None` for a line of one section.
    sections: Option<sections::Sections>,
}

/// The collectors of a train behind the leading one (docs/model.md §7, a train), the nearest first.
#[derive(Debug, Clone)]
pub(super) struct Train {
    /// d_i, m behind the leading collector, and d_i / L_b, beams.
    offsets: Vec<f64>,
    beam_offsets: Vec<f64>,
    /// z_H0 of each, m (over its own statistics window).
    head_static: Vec<f64>,
    /// The contact face's irregularity, read at each one's contact point.
    face: Option<crate::model::irregularity::ContactFace>,
}

/// The state of a [`CoupledStepper`]: the coupled state and the bogie's.
#[derive(Debug, Clone)]
pub struct CoupledRun {
    pub coupled: CoupledState,
    /// Bogie lateral displacement y_b (m) and its rates (the dynamic bogie only).
    pub y_bogie: f64,
    pub v_bogie: f64,
    pub a_bogie: f64,
    /// The collectors behind the leading one, the nearest first (empty for one collector), and
    /// their outputs of the last step ([`Stepper::trailing`]).
    pub trailing: Vec<TrailingRun>,
    pub trailing_out: Vec<stepping::StepOutput<f64>>,
    /// A train's mode shapes at its contact points in the current step, the work space of its
    /// step (empty for one collector).
    pub shapes: Vec<f64>,
    /// Which rail the collector is on and the next one's state (a line of several sections).
    pub sections: Option<SectionRun>,
}

impl CoupledStepper {
    /// The stepper of `model` (`catenary.model = "dynamic"`), on the model's reduced rail
    /// ([`BuiltModel::dynamic_rail`]: the models built through one bank share it). The head's
    /// static height z_H0 makes F_s the static contact force at the rail's mean height over the
    /// statistics window in spans ([`head_static_height`]).
    pub fn of(model: &BuiltModel) -> Result<Self, CoupledError> {
        let p: &Params = model;
        let rail = Arc::clone(model.dynamic_rail().ok_or(CoupledError::Invalid {
            field: "model",
            value: f64::NAN,
            reason: "the coupled step needs the dynamic rail (catenary.model = dynamic)",
        })?);
        let spec = *rail.spec();
        let kc = p.catenary.contact_stiffness.unwrap_or(f64::NAN);
        let s = &p.simulation;
        // Collector i's statistics window on its own path, from D − d_i to L − d_i (the train
        // of length D; d = 0 for the leading collector).
        let train_length = p.train.length();
        let window = |behind: f64| {
            (
                s.skip_spans as f64 * spec.span + (train_length - behind),
                (spec.spans as f64 - s.end_skip_spans as f64) * spec.span - behind,
            )
        };
        let chain = ChainSpec::of(&p.pantograph);
        // On a line of several sections (alike rails): over one rail less its end spans,
        // whatever the window.
        let lead_window = match p.catenary.sections {
            0 | 1 => window(0.0),
            _ => (spec.span, spec.length() - spec.span),
        };
        let z0 = head_static_height(&rail, chain.static_force, kc, lead_window)?;
        let behind = &p.train.pantograph_offsets[1..];
        let train = match behind {
            [] => None,
            _ => Some(Train {
                offsets: behind.to_vec(),
                beam_offsets: behind.iter().map(|d| d / p.track.beam_length).collect(),
                head_static: behind
                    .iter()
                    .map(|&d| head_static_height(&rail, chain.static_force, kc, window(d)))
                    .collect::<Result<_, _>>()?,
                face: crate::model::irregularity::ContactFace::of(p),
            }),
        };
        let base = match (s.full_base_excitation, p.pantograph.model) {
            (false, _) => BaseExcitation::Head,
            // The 2-DOF collector's frame takes −M_exc ζ, as in its own step.
            (true, crate::params::CollectorModel::TwoMass) => {
                let mut loads = [0.0; MAX_CHAIN];
                loads[0] = p.pantograph.m_head;
                loads[1] = p.pantograph.frame_excitation_mass;
                BaseExcitation::Loads(loads)
            }
            (true, crate::params::CollectorModel::Chain) => BaseExcitation::AllMasses,
        };
        let last_offset = chain.static_offset(chain.len().max(1) - 1);
        let mut offsets = [0.0; MAX_CHAIN];
        for (i, o) in offsets.iter_mut().enumerate().take(chain.len()) {
            *o = chain.static_offset(i);
        }
        let mut c = CoupledCoefficients::new(&chain, base, rail, kc, s.dt, z0)?;
        let cat = &p.catenary;
        // One height per bracket of each rail, rail r taking the draws r (N + 1) … (r + 1)(N + 1) − 1.
        let rails = cat.sections.max(1) as usize;
        let heights = match cat.bracket_height_std > 0.0 {
            true => crate::model::irregularity::bracket_heights(
                cat.bracket_height_std,
                cat.irregularity_seed,
                rails * (spec.spans + 1),
            ),
            false => Vec::new(),
        };
        let mut per_rail = heights.chunks_exact(spec.spans + 1);
        if let Some(first) = per_rail.next() {
            c = c.with_bracket_heights(first)?;
        }
        let sections = match rails {
            1 => None,
            _ => Some(sections::Sections {
                count: rails,
                length: spec.length(),
                pitch: spec.length() - cat.overlap_extent(),
                ramp: cat.overlap_ramp.unwrap_or(f64::NAN),
                rise: cat.overlap_rise.unwrap_or(f64::NAN),
                bracket_shapes: heights
                    .chunks_exact(spec.spans + 1)
                    .map(|h| c.rail().bracket_shape(h))
                    .collect::<Result<_, _>>()?,
            }),
        };
        Ok(CoupledStepper {
            sections,
            c,
            base: BaseMotion::new(&p.track, &Bogie::new(&p.bogie), s.dt, s.speed_mps()),
            beam_length: p.track.beam_length,
            last_offset,
            offsets,
            train,
        })
    }

    /// This stepper with its rail's modal loops at `level` ([`super::ModalNewmark::at_level`]);
    /// the results are bitwise the same at every level.
    pub fn at_level(mut self, level: crate::real::SimdLevel) -> Self {
        self.c.modal = Arc::new((*self.c.modal).clone().at_level(level));
        self
    }

    /// How many collectors run: 1, or a train's.
    pub fn collectors(&self) -> usize {
        1 + self.train.as_ref().map_or(0, |t| t.offsets.len())
    }

    /// The loads of a train's K collectors at the leading one's track position `at`, their
    /// bases' accelerations `zeta` given; the trailing ones' face cursors advance.
    pub(super) fn loads<const K: usize>(
        &self,
        train: &Train,
        at: TrackPhase<f64>,
        zeta: &[f64; K],
        trailing: &mut [TrailingRun],
    ) -> train::Loads<K> {
        let lead = at.beam_cycles * self.beam_length;
        let x = std::array::from_fn(|i| {
            if i == 0 {
                lead
            } else {
                lead - train.offsets[i - 1]
            }
        });
        let face = std::array::from_fn(|i| match (i, &train.face) {
            (0, _) => at.gap,
            (_, Some(face)) => face.height_at(x[i], &mut trailing[i - 1].cursor),
            (_, None) => 0.0,
        });
        train::Loads {
            x,
            zeta: *zeta,
            face,
            head_static: std::array::from_fn(|i| match i {
                0 => self.c.head_static,
                _ => train.head_static[i - 1],
            }),
        }
    }

    /// A train's initial state, K collectors.
    fn initial_train<const K: usize>(
        &self,
        train: &Train,
        at: TrackPhase<f64>,
    ) -> (CoupledRun, stepping::StepOutput<f64>) {
        let zeta: [f64; K] = std::array::from_fn(|i| {
            let behind = if i == 0 {
                0.0
            } else {
                train.beam_offsets[i - 1]
            };
            self.base.acceleration(at.beam_cycles - behind, 0.0, 0.0)
        });
        let mut trailing: Vec<TrailingRun> = (1..K)
            .map(|i| TrailingRun {
                u: Vec::new(),
                v: Vec::new(),
                a: Vec::new(),
                y_bogie: 0.0,
                v_bogie: 0.0,
                a_bogie: zeta[i],
                cursor: Default::default(),
            })
            .collect();
        let loads = self.loads(train, at, &zeta, &mut trailing);
        let train::StaticStart {
            rail,
            chains,
            outputs: outs,
        } = self.c.initial_many(&loads);
        let mut chains = chains.into_iter();
        let (u, a) = chains.next().expect("K ≥ 1");
        for (t, (u, a)) in trailing.iter_mut().zip(chains) {
            t.v = vec![0.0; u.len()];
            (t.u, t.a) = (u, a);
        }
        let run = CoupledRun {
            coupled: CoupledState {
                v: vec![0.0; u.len()],
                u,
                a,
                rail,
            },
            y_bogie: 0.0,
            v_bogie: 0.0,
            a_bogie: zeta[0],
            trailing,
            trailing_out: outs[1..].iter().map(|o| output(*o)).collect(),
            shapes: vec![0.0; K * self.c.rail().modes()],
            sections: None,
        };
        (run, output(outs[0]))
    }

    /// Advances a bogie's lateral motion (y_b m, ẏ_b m/s, ÿ_b m/s²) by one step to the beam
    /// phase `beam_cycles` (x / L_b); returns ζ there, m/s² ([`BaseMotion`], the dynamic
    /// bogie's ζ at the predicted ẏ_b).
    #[inline]
    fn bogie_step(&self, beam_cycles: f64, y: &mut f64, v: &mut f64, a: &mut f64) -> f64 {
        let dt = self.c.dt();
        *y += dt * *v + 0.5 * dt * dt * *a;
        *v += 0.5 * dt * *a;
        let zeta = self.base.acceleration(beam_cycles, *y, *v);
        *a = zeta;
        *v += 0.5 * dt * zeta;
        zeta
    }

    /// One step of a train's K collectors.
    fn step_train<const K: usize>(
        &self,
        train: &Train,
        s: &mut CoupledRun,
        at: TrackPhase<f64>,
    ) -> stepping::StepOutput<f64> {
        let mut zeta = [0.0; K];
        for (i, z) in zeta.iter_mut().enumerate() {
            let (behind, y, v, a) = match i {
                0 => (0.0, &mut s.y_bogie, &mut s.v_bogie, &mut s.a_bogie),
                _ => {
                    let t = &mut s.trailing[i - 1];
                    let behind = train.beam_offsets[i - 1];
                    (behind, &mut t.y_bogie, &mut t.v_bogie, &mut t.a_bogie)
                }
            };
            *z = self.bogie_step(at.beam_cycles - behind, y, v, a);
        }
        let loads = self.loads(train, at, &zeta, &mut s.trailing);
        let outs = self
            .c
            .step_many(&mut s.coupled, &mut s.trailing, &mut s.shapes, &loads);
        for (o, out) in s.trailing_out.iter_mut().zip(&outs[1..]) {
            *o = output(*out);
        }
        output(outs[0])
    }

    /// One step on a line of sections (the collector's bogie already stepped, its base
    /// acceleration `zeta`): on one rail, or on two over an overlap.
    fn step_sections(
        &self,
        sections: &sections::Sections,
        (s, run): (&mut CoupledState, &mut SectionRun),
        at: TrackPhase<f64>,
        zeta: f64,
    ) -> StepOutput {
        let x = at.beam_cycles * self.beam_length;
        if run.rail + 1 < sections.count && x > sections.start(run.rail) + sections.length {
            run.advance(&mut s.rail);
        }
        let r = run.rail;
        let local = x - sections.start(r);
        let face = at.gap + sections.rise_at(r, local);
        if r + 1 < sections.count && x >= sections.start(r + 1) {
            let local_next = x - sections.start(r + 1);
            let outs = self.c.step_two_rails(
                (s, &mut run.next),
                [local, local_next],
                zeta,
                [face, at.gap + sections.rise_at(r + 1, local_next)],
                [sections.bracket_shape(r), sections.bracket_shape(r + 1)],
            );
            run.shares = [outs[0].contact_force, outs[1].contact_force];
            sections::combined(outs)
        } else {
            let out = self
                .c
                .step_on(s, local, zeta, face, sections.bracket_shape(r));
            run.shares = [out.contact_force, 0.0];
            out
        }
    }

    /// The coupled coefficients.
    pub fn coefficients(&self) -> &CoupledCoefficients {
        &self.c
    }
}

fn output(out: StepOutput) -> stepping::StepOutput<f64> {
    stepping::StepOutput {
        contact_force: out.contact_force,
        in_contact: out.in_contact,
        rail_uplift: out.rail_uplift,
        support_uplift: out.support_uplift,
    }
}

/// Where an instance's rail sits in a GPU batch's shared rail buffer, and the mesh's scalars
/// ([`crate::model::rail_dynamic::RailTables`]). Offsets count reals from the buffer's start:
/// `coefficients` holds (A_j − 1, B_j, C_j, ω_j) per mode ([`super::ModalNewmark::coefficients`]),
/// `table` the mode table ([`crate::model::rail_dynamic::DynamicRail::mode_table`]), `sag` the nodal sag, `joint_start` and
/// `joints` the joints inside elements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct RailRef<T> {
    /// Retained modes and elements, as reals.
    pub modes: T,
    pub elements: T,
    /// h, m; 1/h, 1/m.
    pub h: T,
    pub inv_h: T,
    /// h³ / (3 EI), m/N.
    pub bubble_scale: T,
    /// The uniform-load and joint sag bubble scales, m.
    pub sag_bubble: T,
    pub joint_sag_scale: T,
    /// Offsets in the rail buffer, reals.
    pub coefficients: T,
    pub table: T,
    pub sag: T,
    pub joint_start: T,
    pub joints: T,
    /// Elements per span, as a real: a bracket at every such node.
    pub elements_per_span: T,
}

/// The per-instance constants of the coupled step as the GPU uploads them (`#[repr(C)]`, reals;
/// `shaders/coupled.wgsl` declares the same struct, `tests/it/shaders.rs` checks the offsets).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct CoupledConstants<T> {
    pub chain: NewmarkChainConstants<T>,
    /// Chain masses, as a real.
    pub chain_len: T,
    /// k_c, N/m.
    pub contact_stiffness: T,
    /// z_H0, m.
    pub head_static: T,
    /// Δt, s.
    pub dt: T,
    /// L_b, m.
    pub beam_length: T,
    /// The finger plates and the bogie.
    pub base: BaseMotion<T>,
    pub rail: RailRef<T>,
}

// SAFETY (both): `#[repr(C)]`, and every field is a `T` or a struct made of `T` alone.
unsafe impl<T: Copy> Reals<T> for RailRef<T> {}
unsafe impl<T: Copy> Reals<T> for CoupledConstants<T> {}
unsafe impl<T: bytemuck::Zeroable> bytemuck::Zeroable for CoupledConstants<T> {}
unsafe impl<T: bytemuck::Pod> bytemuck::Pod for CoupledConstants<T> {}

impl CoupledStepper {
    /// This instance's constants for a GPU batch whose rail buffer holds its rail at `rail`.
    pub fn constants(&self, rail: RailRef<f64>) -> CoupledConstants<f64> {
        CoupledConstants {
            chain: self.c.chain.k,
            chain_len: self.c.chain.len() as f64,
            contact_stiffness: self.c.contact_stiffness,
            head_static: self.c.head_static,
            dt: self.c.dt(),
            beam_length: self.beam_length,
            base: self.base,
            rail,
        }
    }
}

impl Stepper<f64> for CoupledStepper {
    type State = CoupledRun;

    fn initial(&self, at: TrackPhase<f64>) -> (CoupledRun, stepping::StepOutput<f64>) {
        if let Some(train) = &self.train {
            return match self.collectors() {
                2 => self.initial_train::<2>(train, at),
                3 => self.initial_train::<3>(train, at),
                _ => self.initial_train::<4>(train, at),
            };
        }
        let zeta = self.base.acceleration(at.beam_cycles, 0.0, 0.0);
        let (coupled, out) = self
            .c
            .initial(at.beam_cycles * self.beam_length, zeta, at.gap);
        let run = CoupledRun {
            coupled,
            y_bogie: 0.0,
            v_bogie: 0.0,
            a_bogie: zeta,
            trailing: Vec::new(),
            trailing_out: Vec::new(),
            shapes: Vec::new(),
            sections: self.sections.as_ref().map(|_| SectionRun {
                rail: 0,
                next: ModalState::rest(self.c.rail().modes()),
                shares: [out.contact_force, 0.0],
            }),
        };
        (run, output(out))
    }

    fn step(&self, s: &mut CoupledRun, at: TrackPhase<f64>) -> stepping::StepOutput<f64> {
        if let Some(train) = &self.train {
            return match self.collectors() {
                2 => self.step_train::<2>(train, s, at),
                3 => self.step_train::<3>(train, s, at),
                _ => self.step_train::<4>(train, s, at),
            };
        }
        let zeta = self.bogie_step(
            at.beam_cycles,
            &mut s.y_bogie,
            &mut s.v_bogie,
            &mut s.a_bogie,
        );
        if let (Some(sections), Some(run)) = (&self.sections, &mut s.sections) {
            return output(self.step_sections(sections, (&mut s.coupled, run), at, zeta));
        }
        output(self.c.step(
            &mut s.coupled,
            at.beam_cycles * self.beam_length,
            zeta,
            at.gap,
        ))
    }

    fn excursion(&self, s: &CoupledRun) -> f64 {
        let chains = std::iter::once(&s.coupled.u).chain(s.trailing.iter().map(|t| &t.u));
        chains.flatten().fold(0.0, |m, u| m.max(u.abs()))
    }

    fn trailing<'s>(&self, s: &'s CoupledRun) -> &'s [stepping::StepOutput<f64>] {
        &s.trailing_out
    }

    fn rail_forces(&self, s: &CoupledRun) -> Option<[f64; 2]> {
        let run = s.sections.as_ref()?;
        let mut forces = [0.0; 2];
        forces[run.rail % 2] = run.shares[0];
        forces[(run.rail + 1) % 2] = run.shares[1];
        Some(forces)
    }

    fn positions(&self, s: &CoupledRun) -> Positions<f64> {
        let u = &s.coupled.u;
        Positions {
            z_head: self.c.head_static() + u[0],
            z_frame: self.c.head_static() + self.last_offset + u[u.len() - 1],
        }
    }

    fn chain_positions(&self, s: &CoupledRun, out: &mut [f64; MAX_CHAIN]) -> usize {
        let u = &s.coupled.u;
        for (i, (o, u)) in out.iter_mut().zip(u).enumerate() {
            *o = self.c.head_static() + self.offsets[i] + u;
        }
        u.len().min(MAX_CHAIN)
    }
}
