//! Arms with jaws of different drivers behind one type: [`Manipulator`] (`Arm + Gripper`, object
//! safe) and [`erase`], which boxes any arm as `Box<dyn Manipulator<Error = HalError>>` through
//! the HAL's [`mts_hal::ErasedArm`] (which turns the arm's and the jaw's errors into
//! [`HalError`], kind and text kept).

use mts_hal::{Arm, ErasedArm, Gripper, HalError};

/// An arm with a jaw. Implemented for every `Arm + Gripper`; object safe.
pub trait Manipulator: Arm + Gripper {}

impl<T: Arm + Gripper + ?Sized> Manipulator for T {}

/// Boxes `arm` as `Box<dyn Manipulator<Error = HalError>>`.
pub fn erase<A: Arm + Gripper + 'static>(arm: A) -> Box<dyn Manipulator<Error = HalError>> {
    Box::new(ErasedArm(arm))
}
