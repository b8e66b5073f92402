//! The model registry: what a model provides (its declaration, parser and
//! binding, [`Declared`] and [`LeafModel`], written in its own file next to
//! its maths) and the macro that turns the one list of registered models
//! (`crate::models`' `registry!` invocation) into the material's enums and
//! their match arms.
//!
//! The enums keep the dispatch static: a query binds the material's
//! [`Model`](crate::models::Model) into a [`Leaf`](crate::models::Leaf) by
//! one match, and the leaf's `eval`/`sample` are one match more, each arm a
//! direct, inlinable call (no trait object, no pointer to follow).

use super::{Fields, ModelDoc, ParamError, Parser, Query};
use crate::models::{Leaf, Model};

/// A model's declaration and its parser.
pub(crate) trait Declared {
    /// The JSON types it parses, each with its fields declared once: rows of
    /// [`MODELS`](super::MODELS), in the registry's order.
    const DOCS: &'static [ModelDoc];

    /// Parse one object of type `ty` (a name of [`Self::DOCS`]). Unknown
    /// fields are already rejected; the [`Fields`] accessors take each
    /// field's default and range from its declaration.
    fn parse(p: &mut Parser, f: &Fields, ty: &str) -> Result<Model, ParamError>;
}

/// A single (non-layered) model as a material holds it: its parameters
/// (constants or slots), bound per query into a [`Leaf`].
pub(crate) trait LeafModel: Declared {
    /// The model at the values of query `q` (slots read, clamped into
    /// range). Hot: called per query unless the material prebinds it.
    fn bind(&self, q: &Query) -> Leaf<'static>;
    /// The lobe flags of each component.
    fn components(&self) -> Vec<u32>;
    /// Heap bytes it owns (tabulated spectra, lobe lists).
    fn heap_bytes(&self) -> usize {
        0
    }
    /// Its JSON `type`.
    fn type_name(&self) -> &'static str {
        Self::DOCS[0].name
    }
}

/// The registry: one line per model, in the order of [`MODELS`](super::MODELS).
///
/// - `Variant(Desc) => Bound(BoundType), ...;` a single model: `Desc`
///   implements [`LeafModel`] and becomes `Model::Variant`; each bound type
///   (a `Bsdf + AlbedoEstimate` that owns its values) becomes a `Leaf`
///   variant. (`torrancesparrow` binds to one of three, one per microfacet
///   distribution.)
/// - `(Desc);` a declaration whose parser builds another variant: the
///   coatings (which flatten into `Model::Stack`) and the host's BSDF
///   (`Model::External`). These two variants, the composite and the one
///   whose bound form borrows the material, are written by hand here.
///
/// Generated: `Model`, `Leaf`, `Leaf`'s `Bsdf` and `AlbedoEstimate`
/// dispatch, `From<Desc> for Model`, `MODELS`, `parse`, `bind_leaf`,
/// `bind_owned`, `components_of`, `heap_bytes_of` and `type_name_of`.
macro_rules! registry {
    ($( $( $Var:ident )? ( $T:ty ) $( => $( $Leaf:ident ( $B:ty ) ),+ )? ; )*) => {
        /// A parsed model with its parameters (constants or slots).
        #[derive(Clone, Debug, PartialEq)]
        pub(crate) enum Model {
            $( $( $Var($T), )? )*
            /// A BSDF of the host renderer, reached through callbacks.
            External($crate::models::external::External),
            /// Coatings (outermost first) over a base that is not a coating.
            Stack($crate::models::stack::StackDesc),
        }

        $( $(
            impl From<$T> for Model {
                fn from(m: $T) -> Self {
                    Model::$Var(m)
                }
            }
        )? )*

        /// A single (non-layered) model bound to the values of one query.
        #[derive(Clone, Copy, Debug)]
        pub(crate) enum Leaf<'a> {
            $( $( $( $Leaf($B), )+ )? )*
            External($crate::models::external::BoundExternal<'a>),
        }

        impl $crate::bsdf::Bsdf for Leaf<'_> {
            fn flags(&self) -> u32 {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.flags(), )+ )? )*
                    Leaf::External(b) => b.flags(),
                }
            }
            #[inline]
            fn eval(&self, ctx: &$crate::bsdf::Context, wi: glam::Vec3, wo: glam::Vec3) -> $crate::spectrum::Spectrum {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.eval(ctx, wi, wo), )+ )? )*
                    Leaf::External(b) => b.eval(ctx, wi, wo),
                }
            }
            #[inline]
            fn pdf(&self, ctx: &$crate::bsdf::Context, wi: glam::Vec3, wo: glam::Vec3) -> f32 {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.pdf(ctx, wi, wo), )+ )? )*
                    Leaf::External(b) => b.pdf(ctx, wi, wo),
                }
            }
            #[inline]
            fn eval_pdf(
                &self,
                ctx: &$crate::bsdf::Context,
                wi: glam::Vec3,
                wo: glam::Vec3,
            ) -> ($crate::spectrum::Spectrum, f32) {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.eval_pdf(ctx, wi, wo), )+ )? )*
                    Leaf::External(b) => b.eval_pdf(ctx, wi, wo),
                }
            }
            #[inline]
            fn sample(
                &self,
                ctx: &$crate::bsdf::Context,
                wi: glam::Vec3,
                u1: f32,
                u2: glam::Vec2,
            ) -> Option<$crate::bsdf::Sample> {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.sample(ctx, wi, u1, u2), )+ )? )*
                    Leaf::External(b) => b.sample(ctx, wi, u1, u2),
                }
            }
            #[inline]
            fn eval_pdf_sample(
                &self,
                ctx: &$crate::bsdf::Context,
                wi: glam::Vec3,
                wo: glam::Vec3,
                u1: f32,
                u2: glam::Vec2,
            ) -> (($crate::spectrum::Spectrum, f32), Option<$crate::bsdf::Sample>) {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.eval_pdf_sample(ctx, wi, wo, u1, u2), )+ )? )*
                    Leaf::External(b) => b.eval_pdf_sample(ctx, wi, wo, u1, u2),
                }
            }
        }

        impl $crate::models::coating::AlbedoEstimate for Leaf<'_> {
            fn diffuse_fraction(&self) -> f32 {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.diffuse_fraction(), )+ )? )*
                    Leaf::External(b) => b.diffuse_fraction(),
                }
            }
            fn albedo_estimate(&self) -> $crate::spectrum::Spectrum {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.albedo_estimate(), )+ )? )*
                    Leaf::External(b) => b.albedo_estimate(),
                }
            }
            fn glossy_lobe(&self) -> Option<$crate::models::glossy_coat::GlossyLobe> {
                match self {
                    $( $( $( Leaf::$Leaf(b) => b.glossy_lobe(), )+ )? )*
                    Leaf::External(b) => b.glossy_lobe(),
                }
            }
        }

        /// Every model lamina provides: the registered declarations, in order.
        pub const MODELS: &[$crate::material::ModelDoc] = {
            use $crate::material::registry::Declared;
            const N: usize = 0 $( + <$T as Declared>::DOCS.len() )*;
            const ALL: [$crate::material::ModelDoc; N] = {
                let mut all = [$crate::material::ModelDoc { name: "", summary: "", fields: &[] }; N];
                let mut i = 0;
                $(
                    let docs = <$T as Declared>::DOCS;
                    let mut j = 0;
                    while j < docs.len() {
                        all[i] = docs[j];
                        i += 1;
                        j += 1;
                    }
                )*
                all
            };
            &ALL
        };

        /// Parse an object of the registered type `ty`.
        pub(crate) fn parse(
            p: &mut $crate::material::Parser,
            f: &$crate::material::Fields,
            ty: &str,
        ) -> Result<Model, $crate::material::ParamError> {
            use $crate::material::registry::Declared;
            $(
                if <$T as Declared>::DOCS.iter().any(|d| d.name == ty) {
                    return <$T as Declared>::parse(p, f, ty);
                }
            )*
            unreachable!("every declared model is parsed")
        }

        /// Bind a single model (never a stack) for one query.
        #[inline]
        pub(crate) fn bind_leaf<'a>(model: &'a Model, q: &$crate::material::Query) -> Leaf<'a> {
            use $crate::material::registry::LeafModel;
            match model {
                $( $( Model::$Var(m) => m.bind(q), )? )*
                Model::External(e) => Leaf::External($crate::models::external::BoundExternal {
                    desc: e,
                    wavelengths: q.wavelengths,
                    n_channels: q.n_channels,
                    query_user: q.user,
                }),
                Model::Stack(_) => unreachable!("stacks never nest: the parser flattens them"),
            }
        }

        /// A registered single model bound for good (it owns its values);
        /// `None` for the external BSDF and stacks.
        pub(crate) fn bind_owned(model: &Model, q: &$crate::material::Query) -> Option<Leaf<'static>> {
            use $crate::material::registry::LeafModel;
            match model {
                $( $( Model::$Var(m) => Some(m.bind(q)), )? )*
                Model::External(_) | Model::Stack(_) => None,
            }
        }

        /// Component flags: one per coating layer (its reflection lobe; 0
        /// for an index-matched layer, which has none), then the base's.
        pub(crate) fn components_of(model: &Model) -> Vec<u32> {
            use $crate::material::registry::LeafModel;
            match model {
                $( $( Model::$Var(m) => m.components(), )? )*
                Model::External(e) => e.components.clone(),
                Model::Stack(s) => s.components(),
            }
        }

        /// Heap bytes owned by a model (see `Material::heap_bytes`).
        pub(crate) fn heap_bytes_of(model: &Model) -> usize {
            use $crate::material::registry::LeafModel;
            match model {
                $( $( Model::$Var(m) => m.heap_bytes(), )? )*
                Model::External(e) => e.components.capacity() * std::mem::size_of::<u32>(),
                Model::Stack(s) => s.heap_bytes(),
            }
        }

        /// The JSON `type` of a model (a stack's is "roughcoating").
        pub(crate) fn type_name_of(model: &Model) -> &'static str {
            use $crate::material::registry::LeafModel;
            match model {
                $( $( Model::$Var(m) => m.type_name(), )? )*
                Model::External(_) => "external",
                Model::Stack(_) => "roughcoating",
            }
        }
    };
}

pub(crate) use registry;
