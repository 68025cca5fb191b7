//! Prints the Property 3 constants gamma_M and epsilon_M / gamma^(1/3).
fn main() {
    use cdpr_core::controller::dead_zone::{gamma_m, max_slope};
    println!(
        "gamma_M = {:.5}, epsilon_M / gamma^(1/3) = {:.5}",
        gamma_m(),
        max_slope(1.0)
    );
}
