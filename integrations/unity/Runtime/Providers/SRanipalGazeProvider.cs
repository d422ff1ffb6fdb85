// Compiled only with HTC's SRanipal Unity SDK installed and the scripting define
// MESHGAZE_SRANIPAL. Written from the SDK's documented API; not compiled in meshgaze's tests.
#if MESHGAZE_SRANIPAL
using System;
using System.Collections.Concurrent;
using System.Collections.Generic;
using System.Diagnostics;
using System.Runtime.InteropServices;
using UnityEngine;
using ViveSR.anipal.Eye;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Gaze from HTC SRanipal (Vive Pro Eye) at the tracker's 120 Hz, through its eye data
    /// callback (enable <c>SRanipal_Eye_Framework.EnableEyeDataCallback</c>). The combined eye's
    /// <c>gaze_origin_mm</c> and <c>gaze_direction_normalized</c> are in SRanipal's right-handed
    /// device frame with x to the wearer's left: to Unity's head frame <c>(-x, y, z) / 1000</c>
    /// and <c>(-x, y, z)</c> (docs/formats.md, "sranipal", which also says what is not certain).
    /// Valid: bits 0 (origin) and 1 (direction) of <c>eye_data_validata_bit_mask</c>. Each sample
    /// is stamped with the recorder's clock at its arrival (the callback's latency, a few ms, is
    /// not removed).
    /// </summary>
    public sealed class SRanipalGazeProvider : IGazeProvider, IDisposable
    {
        struct Raw
        {
            public long ticks;
            public Vector3 originMm, direction;
            public ulong mask;
        }

        static readonly ConcurrentQueue<Raw> Queue = new ConcurrentQueue<Raw>();
        static readonly Stopwatch Clock = Stopwatch.StartNew();
        static readonly SRanipal_Eye_v2.CallbackBasic Callback = OnEyeData;
        bool registered;

        public SRanipalGazeProvider()
        {
            SRanipal_Eye_v2.WrapperRegisterEyeDataCallback(Marshal.GetFunctionPointerForDelegate(Callback));
            registered = true;
        }

        [AOT.MonoPInvokeCallback(typeof(SRanipal_Eye_v2.CallbackBasic))]
        static void OnEyeData(ref EyeData_v2 data)
        {
            SingleEyeData c = data.verbose_data.combined.eye_data;
            Queue.Enqueue(new Raw
            {
                ticks = Clock.ElapsedTicks,
                originMm = c.gaze_origin_mm,
                direction = c.gaze_direction_normalized,
                mask = c.eye_data_validata_bit_mask,
            });
        }

        public void Poll(double now, List<GazeSample> samples)
        {
            double clockNow = Clock.ElapsedTicks / (double)Stopwatch.Frequency;
            Raw r;
            while (Queue.TryDequeue(out r))
            {
                double time = now - (clockNow - r.ticks / (double)Stopwatch.Frequency);
                var origin = new Vector3(-r.originMm.x, r.originMm.y, r.originMm.z) * 0.001f;
                var direction = new Vector3(-r.direction.x, r.direction.y, r.direction.z);
                samples.Add(new GazeSample(Math.Min(time, now), origin, direction, (r.mask & 3UL) == 3UL));
            }
        }

        public void Dispose()
        {
            if (!registered) return;
            SRanipal_Eye_v2.WrapperUnRegisterEyeDataCallback(Marshal.GetFunctionPointerForDelegate(Callback));
            registered = false;
        }
    }
}
#endif
