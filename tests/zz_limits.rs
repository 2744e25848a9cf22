#[test]
fn limits() {
    let ctx = sphlab::gpu::GpuContext::new(sphlab::gpu::AdapterPreference::Cpu).unwrap();
    println!("{} {:?}", ctx.describe(), ctx.limits.max_storage_buffers_per_shader_stage);
    let desc = sphlab::gpu::wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    let b = desc.backends;
    let instance = sphlab::gpu::wgpu::Instance::new(desc);
    for a in pollster::block_on(instance.enumerate_adapters(b)) {
        let l = a.limits();
        println!(
            "{:?}: storage/stage {} uniform/stage {} bindings/group {}",
            a.get_info().name,
            l.max_storage_buffers_per_shader_stage,
            l.max_uniform_buffers_per_shader_stage,
            l.max_bindings_per_bind_group
        );
    }
}
