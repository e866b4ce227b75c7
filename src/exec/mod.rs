//! The differentiable executor: a `Program` compiled into a `Circuit` with a forward pass over
//! kept intermediate states and an adjoint reverse pass for exact parameter gradients.

pub mod kernel;
