using System;
using System.Collections.Generic;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Gaze from a function of time, for tests and dry runs without a headset: at a fixed rate
    /// (samples at <c>i / rateHz</c> on the recorder's clock, handed over once their time has
    /// come, like a tracker's queue) or, with <c>rateHz = 0</c>, one sample per frame at its time.
    /// </summary>
    public sealed class ScriptedGazeProvider : IGazeProvider
    {
        readonly Func<double, GazeSample> script;
        readonly double rateHz;
        long next;

        /// <param name="script">The sample at a time (its <c>time</c> field is overwritten).</param>
        /// <param name="rateHz">Samples per second, or 0 for one per frame.</param>
        public ScriptedGazeProvider(Func<double, GazeSample> script, double rateHz)
        {
            if (script == null) throw new ArgumentNullException("script");
            if (!(rateHz >= 0)) throw new ArgumentException("rateHz must be >= 0");
            this.script = script;
            this.rateHz = rateHz;
        }

        public void Poll(double now, List<GazeSample> samples)
        {
            if (rateHz == 0)
            {
                samples.Add(At(now));
                return;
            }
            while (next / rateHz <= now)
            {
                samples.Add(At(next / rateHz));
                next++;
            }
        }

        GazeSample At(double time)
        {
            var s = script(time);
            s.time = time;
            return s;
        }
    }
}
