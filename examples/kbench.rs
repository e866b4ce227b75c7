use cvc::sim::kernel::gemm;
use num_complex::Complex64 as C;
fn main() {
    let a: Vec<C> = (0..256)
        .map(|i| C::new((i as f64).sin(), (i as f64).cos()))
        .collect();
    let b = a.clone();
    let mut o = vec![C::default(); 256];
    let n = 200000;
    let t = std::time::Instant::now();
    for _ in 0..n {
        gemm(std::hint::black_box(&a), &b, &mut o, 16, 16, 16);
        std::hint::black_box(&o);
    }
    let dt = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "gemm16: {:.3} us, {:.3} ns/MAC",
        dt * 1e6,
        dt * 1e9 / 4096.0
    );
}
